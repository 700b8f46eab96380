// landmarks.json: the 68 iBUG landmarks (1-based) bound to mesh vertices or
// to points on faces. Format:
//   {"format": "headfit-landmarks/1",
//    "landmarks": [{"ibug": 1, "vertex": 812},
//                  {"ibug": 2, "face": 77, "barycentric": [0.2, 0.3, 0.5]}, ...]}
// The tag is optional (hand-written model folders lack it); a workspace's
// per-photo landmarks.json (core/file_format.h) is refused by name.
#ifndef HEADFIT_MODELS_LANDMARKS_IO_H_
#define HEADFIT_MODELS_LANDMARKS_IO_H_

#include <filesystem>

#include "models/model.h"

namespace headfit {

// Throws InputError naming the file and the entry when the file is per-photo
// landmarks or of a newer version, an index is out of
// range, an iBUG index repeats or lies outside 1..68, or weights are bad.
LandmarkMap ReadLandmarkMap(const std::filesystem::path& path, int num_vertices, int num_faces);
void WriteLandmarkMap(const std::filesystem::path& path, const LandmarkMap& map);

// iBUG 68 mirror partner (1-based): 1 <-> 17, 37 <-> 46, 9 -> 9, ...
int IbugMirror(int ibug_index);

}  // namespace headfit

#endif  // HEADFIT_MODELS_LANDMARKS_IO_H_
