// The bad-input catalogue of issue 9: every entry drives the `headfit`
// executable with one kind of bad input and checks what a user would see:
//   - a normal exit (never a signal), status 1 for an error, or status 0
//     with a warning naming the file and a valid result;
//   - with -q, stderr is exactly one line that names the offending file or
//     option and says what to do;
//   - no temporary file of an unfinished atomic write, no manifest left
//     "running", every JSON file of WORK_DIR parses;
//   - the outputs of earlier, good stages are byte-identical afterwards.
// Inputs are small: subsets of sample_data/photos copied into a temporary
// folder, tiny models written by the test, fake `colmap` shell scripts.
#include <dlib/image_io.h>
#include <dlib/opencv/cv_image.h>
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <opencv2/core.hpp>
#include <thread>

#include "core/file_util.h"
#include "core/testing.h"
#include "render/image_codec.h"
#include "tests/test_util.h"

namespace headfit {
namespace {

using testing::HashTree;
using testing::NonEmptyLines;
using testing::ProcessAlive;
using testing::ProcessOptions;
using testing::ProcessResult;
using Hashes = std::map<std::string, std::string>;

fs::path SamplePhotos() { return testing::SourceDir() / "sample_data" / "photos"; }

void WriteText(const fs::path& path, const std::string& text) {
  fs::create_directories(path.parent_path());
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out << text;
}

void WriteExecutable(const fs::path& path, const std::string& script) {
  WriteText(path, script);
  fs::permissions(path, fs::perms::owner_all | fs::perms::group_read | fs::perms::group_exec |
                            fs::perms::others_read | fs::perms::others_exec);
}

std::string ViewName(int index) {
  char name[32];
  std::snprintf(name, sizeof(name), "view_%03d", index);
  return name;
}

// Views first .. first + count - 1 of the sample set (photo and .pts
// annotation) and the intrinsics sidecar, copied into `dir`.
fs::path CopySamplePhotos(const fs::path& dir, int first, int count) {
  fs::create_directories(dir);
  for (int i = first; i < first + count; ++i) {
    for (const char* ext : {".png", ".pts"}) {
      fs::copy_file(SamplePhotos() / (ViewName(i) + ext), dir / (ViewName(i) + ext));
    }
  }
  fs::copy_file(SamplePhotos() / "intrinsics.json", dir / "intrinsics.json");
  return dir;
}

ProcessResult Headfit(const std::vector<std::string>& args, const ProcessOptions& options = {}) {
  return testing::RunHeadfitProcess(args, options);
}

// A failing entry: status 1 (not a signal, not an internal error) and one
// line on stderr that contains every string of `mentions`.
void ExpectOneLineError(const ProcessResult& result, const std::vector<std::string>& mentions) {
  std::printf("  stderr: %s", result.err.c_str());  // the catalogue's messages, for review
  EXPECT_EQ(result.term_signal, 0)
      << "headfit was killed by signal " << result.term_signal << "; stderr:\n"
      << result.err;
  EXPECT_EQ(result.exit_code, 1) << result.err;
  EXPECT_EQ(NonEmptyLines(result.err).size(), 1u) << "stderr must be one line:\n" << result.err;
  EXPECT_EQ(result.err.find("internal error"), std::string::npos) << result.err;
  for (const std::string& mention : mentions) {
    EXPECT_NE(result.err.find(mention), std::string::npos)
        << "stderr should name '" << mention << "':\n"
        << result.err;
  }
}

// A tolerated entry: status 0, stderr only warnings (-q), which name every
// string of `mentions`.
void ExpectWarnings(const ProcessResult& result, const std::vector<std::string>& mentions) {
  std::printf("  stderr: %s", result.err.c_str());
  EXPECT_EQ(result.term_signal, 0) << result.err;
  EXPECT_EQ(result.exit_code, 0) << result.err;
  for (const std::string& line : NonEmptyLines(result.err)) {
    EXPECT_EQ(line.rfind("warning: ", 0), 0u) << "not a warning: " << line;
  }
  for (const std::string& mention : mentions) {
    EXPECT_NE(result.err.find(mention), std::string::npos)
        << "a warning should name '" << mention << "':\n"
        << result.err;
  }
}

// No unfinished atomic write, no stage claiming to be running, every JSON
// file parses.
void ExpectWorkspaceClean(const fs::path& work) {
  for (const auto& leftover : testing::FindTemporaryFiles(work)) {
    ADD_FAILURE() << "temporary file left behind: " << leftover;
  }
  std::error_code ec;
  if (!fs::is_directory(work, ec)) return;
  for (const auto& entry : fs::recursive_directory_iterator(work)) {
    if (!entry.is_regular_file() || entry.path().extension() != ".json") continue;
    Json json;
    try {
      json = ReadJsonFile(entry.path());
    } catch (const std::exception& e) {
      ADD_FAILURE() << "half-written JSON: " << e.what();
      continue;
    }
    if (entry.path().filename() == "manifest.json") {
      EXPECT_NE(json.value("status", ""), "running") << entry.path();
    }
  }
}

// Every file of `before` is unchanged in `after`, except the manifest and
// log of `failed_stage` (which record the failure) and the files every
// command rewrites.
void ExpectOutputsIntact(const Hashes& before, const Hashes& after,
                         const std::string& failed_stage) {
  EXPECT_FALSE(before.empty());
  for (const auto& [path, hash] : before) {
    // .lock names the last command that held the workspace.
    if (path == "config.yaml" || path == "workspace.json" || path == ".lock") continue;
    if (path == failed_stage + "/manifest.json" || path == failed_stage + "/log.txt") continue;
    const auto it = after.find(path);
    if (it == after.end()) {
      ADD_FAILURE() << "earlier output removed: " << path;
    } else {
      EXPECT_EQ(it->second, hash) << "earlier output changed: " << path;
    }
  }
}

// Photos and a workspace with ingest and landmarks done.
struct Workspace {
  fs::path root;
  fs::path photos;
  fs::path work;
};

void MakeWorkspace(const std::string& name, Workspace* w, int first_view = 4, int views = 4) {
  w->root = testing::MakeTempDir("robust-" + name);
  w->photos = CopySamplePhotos(w->root / "photos", first_view, views);
  w->work = w->root / "work";
  const auto result =
      Headfit({"run", w->photos.string(), "-o", w->work.string(), "--to", "landmarks", "-q"});
  ASSERT_EQ(result.exit_code, 0) << result.err;
}

// Runs the ingest stage on a copy of 3 sample views plus whatever `add`
// writes into the photo folder.
struct IngestRun {
  fs::path photos;
  fs::path work;
  ProcessResult result;
  Json images;  // ingest/images.json, when written
};

IngestRun IngestWithExtras(const std::string& name, const std::function<void(const fs::path&)>& add,
                           int good_views = 3) {
  IngestRun run;
  const fs::path root = testing::MakeTempDir("robust-" + name);
  run.photos = root / "photos";
  if (good_views > 0) {
    CopySamplePhotos(run.photos, 4, good_views);
  } else {
    fs::create_directories(run.photos);
  }
  add(run.photos);
  run.work = root / "work";
  run.result =
      Headfit({"run", run.photos.string(), "-o", run.work.string(), "--to", "ingest", "-q"});
  if (fs::exists(run.work / "ingest" / "images.json")) {
    run.images = ReadJsonFile(run.work / "ingest" / "images.json");
  }
  return run;
}

std::vector<std::string> ImageNames(const Json& images) {
  std::vector<std::string> names;
  for (const Json& image : images.value("images", Json::array())) {
    names.push_back(image.value("name", ""));
  }
  return names;
}

std::vector<std::string> SkippedNames(const Json& images) {
  std::vector<std::string> names;
  for (const Json& skipped : images.value("skipped", Json::array())) {
    names.push_back(skipped.value("name", ""));
  }
  return names;
}

bool Contains(const std::vector<std::string>& list, const std::string& item) {
  return std::find(list.begin(), list.end(), item) != list.end();
}

std::string ReadBytes(const fs::path& path) { return ReadFileToString(path); }

// Encoded by dlib, independently of headfit's own decoder.
std::string JpegOfSampleView(int index) {
  const cv::Mat image = ReadBgrImage(SamplePhotos() / (ViewName(index) + ".png"));
  const fs::path path = testing::MakeTempDir("robust-jpeg") / (ViewName(index) + ".jpg");
  dlib::save_jpeg(dlib::cv_image<dlib::bgr_pixel>(image), path.string(), 95);
  return ReadBytes(path);
}

// ---------------------------------------------------------------- photos --

TEST(RobustnessTest, EmptyPhotoFolder) {
  const fs::path root = testing::MakeTempDir("robust-empty");
  const fs::path empty = root / "empty photos";
  fs::create_directories(empty);
  const auto result = Headfit({"run", empty.string(), "-o", (root / "work").string(), "-q"});
  ExpectOneLineError(result, {empty.string(), "no photos found", "put 10-30 photos"});
  ExpectWorkspaceClean(root / "work");

  // Photos removed after a good run: ingest fails, the earlier results stay.
  Workspace w;
  ASSERT_NO_FATAL_FAILURE(MakeWorkspace("empty-rerun", &w));
  const Hashes before = HashTree(w.work);
  for (int i = 4; i < 8; ++i) fs::remove(w.photos / (ViewName(i) + ".png"));
  const auto rerun = Headfit({"run", w.photos.string(), "-o", w.work.string(), "-q"});
  ExpectOneLineError(rerun, {w.photos.string(), "no photos found"});
  ExpectWorkspaceClean(w.work);
  ExpectOutputsIntact(before, HashTree(w.work), "ingest");
}

TEST(RobustnessTest, NonImageFiles) {
  const auto add = [](const fs::path& dir) {
    WriteText(dir / "notes.jpg", "shopping list, not a photo\n");
    WriteText(dir / "page.png", "<html>not a PNG</html>\n");
    WriteText(dir / "readme.txt", "ignored: not an image extension\n");
  };
  const IngestRun mixed = IngestWithExtras("non-image", add);
  ExpectWarnings(mixed.result, {"notes.jpg", "page.png", "not a JPEG, PNG, TIFF or PPM image"});
  EXPECT_EQ(ImageNames(mixed.images).size(), 3u) << mixed.images.dump(1);
  EXPECT_TRUE(Contains(SkippedNames(mixed.images), "notes.jpg"));
  EXPECT_TRUE(Contains(SkippedNames(mixed.images), "page.png"));
  ExpectWorkspaceClean(mixed.work);

  // Nothing but non-images: one error naming them.
  const IngestRun only_bad = IngestWithExtras("non-image-only", add, /*good_views=*/0);
  ExpectOneLineError(only_bad.result,
                     {"only 0 usable photo(s) of 2", "notes.jpg", "page.png", "add photos"});
  ExpectWorkspaceClean(only_bad.work);
}

TEST(RobustnessTest, TruncatedAndCorruptJpegAndPng) {
  const IngestRun run = IngestWithExtras("corrupt", [](const fs::path& dir) {
    const std::string jpeg = JpegOfSampleView(8);
    WriteText(dir / "good.jpg", jpeg);
    WriteText(dir / "truncated.jpg", jpeg.substr(0, jpeg.size() / 2));
    std::string bad_marker = jpeg;
    bad_marker[2] = 0x12;  // the first segment no longer starts with 0xFF
    WriteText(dir / "corrupt.jpg", bad_marker);
    // Damaged entropy-coded data: libjpeg warns "Corrupt JPEG data" and
    // decodes it anyway (filling in grey) or stops at a bogus marker.
    std::string damaged = jpeg;
    for (size_t k = damaged.size() / 2; k < damaged.size() / 2 + 64; ++k) damaged[k] ^= 0x5a;
    WriteText(dir / "damaged.jpg", damaged);
    const std::string png = ReadBytes(SamplePhotos() / "view_009.png");
    WriteText(dir / "truncated.png", png.substr(0, png.size() / 2));
    // The first IDAT chunk's CRC damaged (flipping bytes inside the data
    // would make the error depend on the photo's content).
    std::string flipped = png;
    const size_t idat = flipped.find("IDAT");
    ASSERT_NE(idat, std::string::npos);
    ASSERT_GE(idat, 4u);
    size_t length = 0;
    for (size_t k = idat - 4; k < idat; ++k)
      length = length << 8 | static_cast<uint8_t>(flipped[k]);
    ASSERT_LE(idat + 8 + length, flipped.size());
    for (size_t k = idat + 4 + length; k < idat + 8 + length; ++k) flipped[k] ^= 0x5a;
    WriteText(dir / "corrupt.png", flipped);
  });
  ExpectWarnings(run.result, {"truncated.jpg", "truncated JPEG", "corrupt.jpg", "damaged.jpg",
                              "Corrupt JPEG data", "truncated.png", "truncated PNG", "corrupt.png",
                              "CRC error"});
  const auto names = ImageNames(run.images);
  EXPECT_EQ(names.size(), 4u) << run.images.dump(1);
  EXPECT_TRUE(Contains(names, "good.jpg"));
  for (const char* bad :
       {"truncated.jpg", "corrupt.jpg", "damaged.jpg", "truncated.png", "corrupt.png"}) {
    EXPECT_TRUE(Contains(SkippedNames(run.images), bad)) << bad;
  }
  ExpectWorkspaceClean(run.work);
}

TEST(RobustnessTest, ZeroByteFile) {
  const IngestRun run = IngestWithExtras("zero-byte", [](const fs::path& dir) {
    WriteText(dir / "empty.png", "");
    WriteText(dir / "empty.jpg", "");
  });
  ExpectWarnings(run.result, {"empty.png", "empty.jpg", "empty file (0 bytes)"});
  EXPECT_EQ(ImageNames(run.images).size(), 3u);
  EXPECT_TRUE(Contains(SkippedNames(run.images), "empty.png"));
  ExpectWorkspaceClean(run.work);
}

TEST(RobustnessTest, HeaderClaims20000x20000) {
  const IngestRun run = IngestWithExtras("huge-header", [](const fs::path& dir) {
    // A PNG signature and an IHDR chunk for 20000 x 20000 RGB, then junk.
    std::string png("\x89PNG\r\n\x1a\n\0\0\0\x0dIHDR\0\0\x4e\x20\0\0\x4e\x20\x08\x02\0\0\0", 29);
    png += std::string(4, '\0') + std::string(1000, 'x') + "IEND" + std::string(4, '\0');
    WriteText(dir / "huge.png", png);
    // A JPEG whose frame header (SOF0) says 20000 x 20000.
    std::string jpeg("\xff\xd8\xff\xc0\x00\x11\x08\x4e\x20\x4e\x20\x03", 12);
    jpeg += std::string(9, '\x11') + std::string(1000, '\0') + "\xff\xd9";
    WriteText(dir / "huge.jpg", jpeg);
  });
  ExpectWarnings(run.result, {"huge.png", "huge.jpg", "20000x20000", "ingest.max_pixels"});
  EXPECT_EQ(ImageNames(run.images).size(), 3u);
  // Refused from the header: nothing near 20000^2 * 3 bytes was allocated.
  EXPECT_LT(run.result.max_rss_kb, 400 * 1024) << "peak memory " << run.result.max_rss_kb << " KiB";
  ExpectWorkspaceClean(run.work);
}

TEST(RobustnessTest, PhotosWithNoFace) {
  // Noise images without annotations: the detector finds no face.
  const fs::path root = testing::MakeTempDir("robust-no-face");
  const fs::path photos = root / "photos";
  fs::create_directories(photos);
  cv::RNG rng(7);
  for (int i = 0; i < 3; ++i) {
    cv::Mat image(240, 320, CV_8UC3);
    rng.fill(image, cv::RNG::UNIFORM, 0, 255);
    WriteImageAtomic(photos / ("noise_" + std::to_string(i) + ".png"), image);
  }
  const fs::path work = root / "work";
  ASSERT_EQ(
      Headfit({"run", photos.string(), "-o", work.string(), "--to", "ingest", "-q"}).exit_code, 0);
  const Hashes before = HashTree(work);
  const auto result =
      Headfit({"run", photos.string(), "-o", work.string(), "--to", "landmarks", "-q"});
  ExpectOneLineError(result, {"no face found in 3 of 3 photos", "noise_0.png", "annotations"});
  ExpectWorkspaceClean(work);
  ExpectOutputsIntact(before, HashTree(work), "landmarks");
}

TEST(RobustnessTest, Duplicates) {
  const IngestRun run = IngestWithExtras("duplicates", [](const fs::path& dir) {
    fs::copy_file(dir / "view_004.png", dir / "view_004_copy.png");
  });
  // The first by name is kept.
  ExpectWarnings(run.result, {"view_004_copy.png", "duplicate of view_004.png"});
  const auto names = ImageNames(run.images);
  EXPECT_EQ(names.size(), 3u);
  EXPECT_TRUE(Contains(names, "view_004.png"));
  ExpectWorkspaceClean(run.work);
}

TEST(RobustnessTest, AllPhotosFromOneViewpoint) {
  // One view photographed four times (pixel noise, so no duplicates).
  const fs::path root = testing::MakeTempDir("robust-one-viewpoint");
  const fs::path photos = root / "photos";
  fs::create_directories(photos);
  const cv::Mat view = ReadBgrImage(SamplePhotos() / "view_005.png");
  Json sidecar = ReadJsonFile(SamplePhotos() / "intrinsics.json");
  Json images = Json::object();
  cv::RNG rng(5);
  for (int i = 0; i < 4; ++i) {
    const std::string name = "shot_" + std::to_string(i);
    cv::Mat noise(view.size(), CV_16SC3), shot;
    rng.fill(noise, cv::RNG::NORMAL, 0, 2);
    view.convertTo(shot, CV_16SC3);
    shot += noise;
    shot.convertTo(shot, CV_8UC3);
    WriteImageAtomic(photos / (name + ".png"), shot);
    fs::copy_file(SamplePhotos() / "view_005.pts", photos / (name + ".pts"));
    images[name + ".png"] = sidecar["images"]["view_005.png"];
  }
  sidecar["images"] = images;
  WriteText(photos / "intrinsics.json", sidecar.dump(2));
  const fs::path work = root / "work";
  ASSERT_EQ(
      Headfit({"run", photos.string(), "-o", work.string(), "--to", "landmarks", "-q"}).exit_code,
      0);
  const Hashes before = HashTree(work);
  // Refused before COLMAP runs (which would register a degenerate pair).
  const auto result =
      Headfit({"run", photos.string(), "-o", work.string(), "--to", "reconstruct", "-q"});
  ExpectOneLineError(result, {photos.string(),
                              "all 4 photos show the face from the same "
                              "direction",
                              "take one every 15-30 degrees"});
  ExpectWorkspaceClean(work);
  ExpectOutputsIntact(before, HashTree(work), "reconstruct");
}

TEST(RobustnessTest, UnreadablePermissions) {
  // root reads files whatever their mode: run headfit as `nobody` then.
  ProcessOptions as_user;
  if (::geteuid() == 0) {
    if (::access("/usr/bin/setpriv", X_OK) != 0) {
      GTEST_SKIP() << "running as root, where chmod 000 does not stop reads, and setpriv "
                      "(util-linux) to drop to nobody is missing";
    }
    as_user.prefix = {"setpriv", "--reuid=65534", "--regid=65534", "--clear-groups"};
    const std::string can_run = "setpriv --reuid=65534 --regid=65534 --clear-groups test -x '" +
                                std::string(HEADFIT_EXECUTABLE) + "' -a -r '" +
                                (testing::SourceDir() / "configs" / "default.yaml").string() + "'";
    if (std::system(can_run.c_str()) != 0) {
      GTEST_SKIP() << "running as root, and user nobody cannot run " << HEADFIT_EXECUTABLE
                   << " or read configs/default.yaml here";
    }
  }
  const fs::path root = testing::MakeTempDir("robust-unreadable");
  fs::permissions(root, fs::perms::all);  // nobody writes the workspace here
  const fs::path photos = CopySamplePhotos(root / "photos", 4, 3);
  WriteText(photos / "secret.png", ReadBytes(SamplePhotos() / "view_010.png"));
  fs::permissions(photos / "secret.png", fs::perms::none);
  const fs::path work = root / "work";
  const auto result =
      Headfit({"run", photos.string(), "-o", work.string(), "--to", "ingest", "-q"}, as_user);
  ExpectWarnings(result, {"secret.png", "cannot open for reading", "permission denied"});
  const Json images = ReadJsonFile(work / "ingest" / "images.json");
  EXPECT_EQ(ImageNames(images).size(), 3u);
  EXPECT_TRUE(Contains(SkippedNames(images), "secret.png"));
  ExpectWorkspaceClean(work);

  // Every photo unreadable: one error.
  for (int i = 4; i < 7; ++i) fs::permissions(photos / (ViewName(i) + ".png"), fs::perms::none);
  const auto none = Headfit(
      {"run", photos.string(), "-o", (root / "work2").string(), "--to", "ingest", "-q"}, as_user);
  ExpectOneLineError(none, {"only 0 usable photo(s)", "permission denied"});
}

// A size-limited tmpfs (root only; mount(8) from util-linux), unmounted when
// the test ends.
class SmallDisk {
 public:
  explicit SmallDisk(const fs::path& dir, const std::string& size) : dir_(dir) {
    fs::create_directories(dir_);
    mounted_ = ::geteuid() == 0 &&
               std::system(("mount -t tmpfs -o size=" + size + " tmpfs '" + dir_.string() +
                            "' 2>/dev/null").c_str()) == 0;
  }
  ~SmallDisk() {
    if (mounted_) std::system(("umount '" + dir_.string() + "'").c_str());
  }
  bool mounted() const { return mounted_; }
  bool Resize(const std::string& size) const {
    return std::system(("mount -o remount,size=" + size + " '" + dir_.string() + "'").c_str()) ==
           0;
  }

 private:
  fs::path dir_;
  bool mounted_ = false;
};

TEST(RobustnessTest, DiskFillsUpDuringAStage) {
  // 256 KiB hold the workspace's files and the ingest stage's, not the
  // landmarks stage's overlays and masks of three 1024x768 photos.
  const fs::path root = testing::MakeTempDir("robust-disk-full");
  const fs::path photos = CopySamplePhotos(root / "photos", 4, 3);
  const SmallDisk disk(root / "disk", "256k");
  if (!disk.mounted()) {
    GTEST_SKIP() << "cannot mount a size-limited tmpfs here (needs root and mount(8))";
  }
  const fs::path work = root / "disk" / "work";
  const auto result =
      Headfit({"run", photos.string(), "-o", work.string(), "--to", "landmarks", "-q"});
  ExpectOneLineError(result, {"landmarks", "cannot write",
                              "the disk holding " + work.string() + " is full",
                              "run the same command again to resume"});
  ExpectWorkspaceClean(work);
  // The failed stage is not trusted: "failed", or still "running" when even
  // its manifest could not be written.
  const std::string status = ReadJsonFile(work / "landmarks" / "manifest.json").value("status", "");
  EXPECT_TRUE(status == "failed" || status == "running") << status;
  EXPECT_EQ(ReadJsonFile(work / "ingest" / "manifest.json").value("status", ""), "done");

  // With room again the same command resumes at the stage that failed.
  ASSERT_TRUE(disk.Resize("64m"));
  const auto resumed =
      Headfit({"run", photos.string(), "-o", work.string(), "--to", "landmarks"});
  EXPECT_EQ(resumed.exit_code, 0) << resumed.err;
  EXPECT_NE(resumed.err.find("ingest: up to date, skipped"), std::string::npos) << resumed.err;
  EXPECT_EQ(ReadJsonFile(work / "landmarks" / "manifest.json").value("status", ""), "done");
  ExpectWorkspaceClean(work);
}

TEST(RobustnessTest, OutputFolderNotWritable) {
  // root writes anywhere: run headfit as `nobody`, as UnreadablePermissions does.
  ProcessOptions as_user;
  if (::geteuid() == 0) {
    if (::access("/usr/bin/setpriv", X_OK) != 0) {
      GTEST_SKIP() << "running as root, and setpriv (util-linux) to drop to nobody is missing";
    }
    as_user.prefix = {"setpriv", "--reuid=65534", "--regid=65534", "--clear-groups"};
  }
  const fs::path root = testing::MakeTempDir("robust-readonly");
  fs::permissions(root, fs::perms::all);
  const fs::path photos = CopySamplePhotos(root / "photos", 4, 3);
  fs::create_directories(root / "readonly");
  fs::permissions(root / "readonly", fs::perms::owner_all | fs::perms::group_read |
                                         fs::perms::group_exec | fs::perms::others_read |
                                         fs::perms::others_exec);
  const fs::path work = root / "readonly" / "work";
  const auto result = Headfit({"run", photos.string(), "-o", work.string(), "-q"}, as_user);
  ExpectOneLineError(result, {work.string(), "cannot create the output folder",
                              "Permission denied", "write to"});
  EXPECT_FALSE(fs::exists(work));
}

TEST(RobustnessTest, PhotoChangesDuringTheRun) {
  // Ingest has read the photos; one is replaced before the landmarks stage
  // reads it (as a sync tool or an editor might while a run goes on).
  const fs::path root = testing::MakeTempDir("robust-changed");
  const fs::path photos = CopySamplePhotos(root / "photos", 4, 3);
  const fs::path work = root / "work";
  const auto ingest = Headfit({"run", photos.string(), "-o", work.string(), "--to", "ingest", "-q"});
  ASSERT_EQ(ingest.exit_code, 0) << ingest.err;
  const Hashes before = HashTree(work);
  WriteText(photos / (ViewName(5) + ".png"), ReadBytes(SamplePhotos() / (ViewName(9) + ".png")));
  const auto result = Headfit({"landmarks", work.string(), "-q"});
  ExpectOneLineError(result, {ViewName(5) + ".png", "changed since the ingest stage read it",
                              "run the same command again"});
  ExpectWorkspaceClean(work);
  ExpectOutputsIntact(before, HashTree(work), "landmarks");
  // The next run sees the change itself and starts again from ingest.
  const auto rerun = Headfit({"run", photos.string(), "-o", work.string(), "--to", "landmarks"});
  EXPECT_EQ(rerun.exit_code, 0) << rerun.err;
  EXPECT_NE(rerun.err.find("ingest: running"), std::string::npos) << rerun.err;
}

TEST(RobustnessTest, PathsWithSpacesAndNonAsciiNamesWork) {
  const fs::path root = testing::MakeTempDir("robust-names") / "my phötos – Zoë";
  const fs::path photos = root / "Fotos für José";
  fs::create_directories(photos);
  Json sidecar = ReadJsonFile(SamplePhotos() / "intrinsics.json");
  Json renamed = Json::object();
  for (int i = 4; i < 8; ++i) {
    const std::string name = "vue " + std::to_string(i) + " – ü";
    fs::copy_file(SamplePhotos() / (ViewName(i) + ".png"), photos / (name + ".png"));
    fs::copy_file(SamplePhotos() / (ViewName(i) + ".pts"), photos / (name + ".pts"));
    renamed[name + ".png"] = sidecar["images"][ViewName(i) + ".png"];
  }
  sidecar["images"] = renamed;
  WriteText(photos / "intrinsics.json", sidecar.dump(2));
  const fs::path work = root / "arbeit ü";
  const auto result =
      Headfit({"run", photos.string(), "-o", work.string(), "--to", "reconstruct", "-q", "--set",
               "reconstruct.max_image_size=640", "--set", "reconstruct.use_masks=false"});
  EXPECT_EQ(result.exit_code, 0) << result.err;
  const Json cameras = ReadJsonFile(work / "reconstruct" / "cameras.json");
  EXPECT_GE(cameras.value("num_registered", 0), 3) << cameras.dump(1);
  EXPECT_TRUE(cameras["images"].contains("vue 5 – ü.png")) << cameras.dump(1);
  const Json landmarks = ReadJsonFile(work / "landmarks" / "landmarks.json");
  EXPECT_EQ(landmarks["images"]["vue 5 – ü.png"].value("backend", ""), "file");
  ExpectWorkspaceClean(work);
}

// ---------------------------------------------------------------- models --

// An octahedron with two morph parameters: small enough to write here.
constexpr const char* kTinyBase =
    "v 1 0 0\nv -1 0 0\nv 0 1 0\nv 0 -1 0\nv 0 0 1\nv 0 0 -1\n"
    "f 1 3 5\nf 3 2 5\nf 2 4 5\nf 4 1 5\nf 3 1 6\nf 2 3 6\nf 4 2 6\nf 1 4 6\n";

fs::path WriteTinyModel(const fs::path& dir) {
  WriteText(dir / "base.obj", kTinyBase);
  WriteText(dir / "targets" / "width.target", "# x of the side vertices\n0 0.5 0 0\n1 -0.5 0 0\n");
  WriteText(dir / "targets" / "height.target", "2 0 0.5 0\n3 0 -0.5 0\n");
  WriteText(dir / "model.json", R"({"format": "headfit-model/1", "name": "tiny",
    "base_mesh": "base.obj", "units": "mm",
    "params": [
      {"name": "width", "min": -1, "max": 1, "neutral": 0,
       "targets": [{"file": "targets/width.target"}]},
      {"name": "height", "min": -1, "max": 1, "neutral": 0,
       "targets": [{"file": "targets/height.target"}]}]})");
  return dir;
}

// `headfit model info` on a copy of the tiny model broken by `damage`.
void ExpectModelRejected(const std::string& name,
                         const std::function<void(const fs::path&)>& damage,
                         const std::vector<std::string>& mentions) {
  SCOPED_TRACE(name);
  const fs::path dir = WriteTinyModel(testing::MakeTempDir("robust-model-" + name) / "model");
  damage(dir);
  ExpectOneLineError(Headfit({"model", "info", dir.string()}), mentions);
}

TEST(RobustnessTest, BadModelMissingFiles) {
  ExpectModelRejected("no-base", [](const fs::path& d) { fs::remove(d / "base.obj"); },
                      {"base.obj", "no such file"});
  ExpectModelRejected("no-target",
                      [](const fs::path& d) { fs::remove(d / "targets" / "height.target"); },
                      {"height.target", "does not exist"});
  ExpectModelRejected("no-model-json", [](const fs::path& d) { fs::remove(d / "model.json"); },
                      {"has no model.json"});
  ExpectModelRejected("no-program",
                      [](const fs::path& d) {
                        WriteText(d / "model.json",
                                  R"({"type": "command", "command": ["./missing-generator"],
                                      "params": [{"name": "a", "min": 0, "max": 1}]})");
                      },
                      {"missing-generator", "program not found"});
}

TEST(RobustnessTest, BadModelMalformedFiles) {
  ExpectModelRejected("json",
                      [](const fs::path& d) { WriteText(d / "model.json", "{\"format\": "); },
                      {"model.json", "invalid JSON"});
  ExpectModelRejected("obj",
                      [](const fs::path& d) { WriteText(d / "base.obj", "v 1 0\nf 1 2 3\n"); },
                      {"base.obj:1", "vertex needs 3 coordinates"});
  ExpectModelRejected(
      "target", [](const fs::path& d) { WriteText(d / "targets" / "width.target", "0 0.5 0\n"); },
      {"width.target:1", "vertex_index dx dy dz"});
  ExpectModelRejected("xml",
                      [](const fs::path& d) {
                        fs::remove(d / "model.json");
                        WriteText(d / "avatar_lad.xml",
                                  "<linden_avatar version=\"2.0\"><param id=");
                      },
                      {"avatar_lad.xml"});
}

TEST(RobustnessTest, BadModelMalformedLlm) {
  HEADFIT_REQUIRE_SHARED("lad/avatar_lad.xml");
  const fs::path dir = testing::MakeTempDir("robust-llm") / "lad";
  fs::create_directories(dir);
  const fs::path shared = testing::SharedDataDir() / "lad";
  fs::copy_file(shared / "avatar_lad.xml", dir / "avatar_lad.xml");
  for (const auto& entry : fs::directory_iterator(shared)) {
    if (entry.path().extension() != ".llm") continue;
    const std::string bytes = ReadBytes(entry.path());
    // The head mesh cut off after its header; the other meshes intact.
    WriteText(dir / entry.path().filename(),
              entry.path().filename() == "avatar_head.llm" ? bytes.substr(0, 200) : bytes);
  }
  ExpectOneLineError(Headfit({"model", "info", (dir / "avatar_lad.xml").string()}),
                     {"avatar_head.llm", "byte offset"});
}

TEST(RobustnessTest, BadModelNonFiniteNumbers) {
  ExpectModelRejected(
      "nan-target",
      [](const fs::path& d) { WriteText(d / "targets" / "width.target", "0 nan 0 0\n"); },
      {"width.target:1", "not a finite number"});
  ExpectModelRejected(
      "inf-obj",
      [](const fs::path& d) { WriteText(d / "base.obj", std::string("v inf 0 0\n") + kTinyBase); },
      {"base.obj:1", "bad vertex coordinate 'inf'"});
  ExpectModelRejected("nan-range",
                      [](const fs::path& d) {
                        std::string json = ReadBytes(d / "model.json");
                        json.replace(json.find("\"max\": 1"), 8, "\"max\": NaN");
                        WriteText(d / "model.json", json);
                      },
                      {"model.json", "invalid JSON"});
}

TEST(RobustnessTest, BadModelIndexOutOfRange) {
  ExpectModelRejected("target-index",
                      [](const fs::path& d) {
                        WriteText(d / "targets" / "height.target", "2 0 0.5 0\n600 0 -0.5 0\n");
                      },
                      {"height.target:2", "vertex index 600 is out of range", "6 vertices"});
  ExpectModelRejected(
      "face-index",
      [](const fs::path& d) { WriteText(d / "base.obj", std::string(kTinyBase) + "f 1 2 99\n"); },
      {"base.obj", "face 8 uses vertex 98", "6 vertices"});
  ExpectModelRejected(
      "landmark-index",
      [](const fs::path& d) {
        WriteText(d / "landmarks.json", R"({"landmarks": [{"ibug": 1, "vertex": 6}]})");
        std::string json = ReadBytes(d / "model.json");
        json.replace(json.find("\"units\""), 7, "\"landmarks\": \"landmarks.json\", \"units\"");
        WriteText(d / "model.json", json);
      },
      {"landmarks.json", "vertex 6"});
}

TEST(RobustnessTest, BadModelFailsRunBeforeAnyStage) {
  Workspace w;
  ASSERT_NO_FATAL_FAILURE(MakeWorkspace("bad-model-run", &w));
  const Hashes before = HashTree(w.work);
  const fs::path model = WriteTinyModel(w.root / "broken model");
  WriteText(model / "targets" / "width.target", "0 0.5 0 oops\n");
  const auto result =
      Headfit({"run", w.photos.string(), "-o", w.work.string(), "--model", model.string(), "-q"});
  ExpectOneLineError(result, {"width.target:1", "'oops' is not a finite number"});
  EXPECT_EQ(HashTree(w.work), before) << "the workspace must not change at all";
  ExpectWorkspaceClean(w.work);
}

TEST(RobustnessTest, CalibratedTopologyDiffersFromModel) {
  const fs::path root = testing::MakeTempDir("robust-topology");
  const fs::path model = WriteTinyModel(root / "model");
  const fs::path out = root / "fit out";
  // A good standalone fit first: its outputs must survive the bad ones.
  const auto good = Headfit({"fit", "--model", model.string(), "--calibrated",
                             (model / "base.obj").string(), "-o", out.string(), "-q"});
  ASSERT_EQ(good.exit_code, 0) << good.err;
  ASSERT_TRUE(fs::exists(out / "params.json"));
  const Hashes before = HashTree(out);

  const std::string base = kTinyBase;
  // One vertex fewer.
  WriteText(root / "fewer.obj", "v 1 0 0\nv -1 0 0\nv 0 1 0\nv 0 -1 0\nv 0 0 1\nf 1 3 5\n");
  ExpectOneLineError(Headfit({"fit", "--model", model.string(), "--calibrated",
                              (root / "fewer.obj").string(), "-o", out.string(), "-q"}),
                     {"fewer.obj", "5 vertices", "has 6", "vertex order"});
  // The same vertices, other faces: the vertex order is not the model's.
  std::string reordered = base;
  reordered.replace(reordered.find("f 1 3 5"), 7, "f 1 5 3");
  WriteText(root / "other faces.obj", reordered);
  ExpectOneLineError(Headfit({"fit", "--model", model.string(), "--calibrated",
                              (root / "other faces.obj").string(), "-o", out.string(), "-q"}),
                     {"other faces.obj", "face 1 differs"});
  EXPECT_EQ(HashTree(out), before);
  ExpectWorkspaceClean(out);
}

// --------------------------------------------------------------- configs --

class BadConfigTest : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_NO_FATAL_FAILURE(
        MakeWorkspace(::testing::UnitTest::GetInstance()->current_test_info()->name(), &w_));
    before_ = HashTree(w_.work);
  }
  // `headfit run` with extra arguments must fail with one line naming all of
  // `mentions`, before any stage runs: the workspace does not change.
  void ExpectRejected(const std::vector<std::string>& extra,
                      const std::vector<std::string>& mentions) {
    std::vector<std::string> args = {"run", w_.photos.string(), "-o", w_.work.string(), "-q"};
    args.insert(args.end(), extra.begin(), extra.end());
    ExpectOneLineError(Headfit(args), mentions);
    EXPECT_EQ(HashTree(w_.work), before_) << "the workspace must not change at all";
    ExpectWorkspaceClean(w_.work);
  }
  Workspace w_;
  Hashes before_;
};

TEST_F(BadConfigTest, UnknownKey) {
  const fs::path config = w_.root / "my config.yaml";
  WriteText(config, "fit:\n  solver: irls\n  no_such_option: 1\n");
  ExpectRejected({"--config", config.string()},
                 {"my config.yaml", "unknown option 'fit.no_such_option'"});
  ExpectRejected({"--set", "calibrate.stiffnes=3"}, {"calibrate.stiffnes", "unknown option"});
}

TEST_F(BadConfigTest, WrongType) {
  const fs::path config = w_.root / "types.yaml";
  WriteText(config, "calibrate:\n  rigid_only: maybe\n");
  ExpectRejected({"--config", config.string()},
                 {"types.yaml", "calibrate.rigid_only", "must be a boolean, got a string"});
  ExpectRejected({"--set", "fit.max_iterations=many"},
                 {"fit.max_iterations", "must be an integer"});
  ExpectRejected({"--set", "reconstruct.mapper_args=3"},
                 {"reconstruct.mapper_args", "must be a list"});
}

TEST_F(BadConfigTest, OutOfRange) {
  // Options of the last stages fail before the first stage runs.
  ExpectRejected({"--set", "calibrate.trim_fraction=2"}, {"calibrate.trim_fraction"});
  ExpectRejected({"--set", "report.image_width=10"}, {"report.image_width", "[64, 4096]"});
  ExpectRejected({"--set", "fit.solver=magic"}, {"fit.solver"});
  ExpectRejected({"--set", "model.command_timeout_s=-1"}, {"model.command_timeout_s"});
  ExpectRejected({"--set", "fit.refine_min_landmark_trust=1.5"},
                 {"fit.refine_min_landmark_trust", "[0, 1]"});
  ExpectRejected({"--set", "fit.refine_levels=0"}, {"fit.refine_levels", ">= 1"});
  ExpectRejected({"--set", "fit.refine_landmark_share=-1"},
                 {"fit.refine_landmark_share", "[0, 1e6]"});
  ExpectRejected({"--set", "reconstruct.landmark_tracks_max_error_px=-1"},
                 {"reconstruct.landmark_tracks_max_error_px", ">= 0"});
}

// ---------------------------------------------------------------- COLMAP --

class ColmapFaultTest : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_NO_FATAL_FAILURE(
        MakeWorkspace(::testing::UnitTest::GetInstance()->current_test_info()->name(), &w_));
    before_ = HashTree(w_.work);
  }
  ProcessResult Reconstruct(const std::vector<std::string>& extra,
                            const ProcessOptions& options = {}) {
    // Without face masks, whose dilation costs seconds per run here.
    std::vector<std::string> args = {
        "run",   w_.photos.string(),           "-o", w_.work.string(), "-q", "--to", "reconstruct",
        "--set", "reconstruct.use_masks=false"};
    args.insert(args.end(), extra.begin(), extra.end());
    return Headfit(args, options);
  }
  // After a failed reconstruct: ingest and landmarks intact, nothing
  // half-written, the reconstruct manifest says failed.
  void ExpectReconstructFailedCleanly() {
    ExpectWorkspaceClean(w_.work);
    ExpectOutputsIntact(before_, HashTree(w_.work), "reconstruct");
    const Json manifest = ReadJsonFile(w_.work / "reconstruct" / "manifest.json");
    EXPECT_EQ(manifest.value("status", ""), "failed");
  }
  Workspace w_;
  Hashes before_;
};

TEST_F(ColmapFaultTest, MissingFromPathOrConfig) {
  ExpectOneLineError(
      Reconstruct({"--set", "reconstruct.colmap=/nonexistent/colmap"}),
      {"'/nonexistent/colmap' not found", "apt-get install colmap", "reconstruct.colmap"});
  ExpectReconstructFailedCleanly();
  ProcessOptions no_colmap;
  no_colmap.env = {"PATH=/nonexistent-bin"};
  ExpectOneLineError(Reconstruct({}, no_colmap), {"is not on PATH", "reconstruct.colmap"});
  ExpectReconstructFailedCleanly();
}

TEST_F(ColmapFaultTest, Crashes) {
  const fs::path exits = w_.root / "bin" / "colmap-exit-139";
  WriteExecutable(exits, "#!/bin/sh\necho \"fake colmap $1: Segmentation fault\" >&2\nexit 139\n");
  ExpectOneLineError(Reconstruct({"--set", "reconstruct.colmap=" + exits.string()}),
                     {"COLMAP `feature_extractor` failed (exit status 139)", "log.txt"});
  ExpectReconstructFailedCleanly();

  const fs::path segfaults = w_.root / "bin" / "colmap-segv";
  WriteExecutable(segfaults, "#!/bin/sh\necho \"fake colmap $1 starting\"\nkill -SEGV $$\n");
  ExpectOneLineError(Reconstruct({"--set", "reconstruct.colmap=" + segfaults.string()}),
                     {"COLMAP `feature_extractor` crashed (signal 11", "starting"});
  ExpectReconstructFailedCleanly();
}

TEST_F(ColmapFaultTest, RegistersTooFewImages) {
  // The real COLMAP, but the mapper's models keep only two images.
  const fs::path real = "/usr/bin/colmap";
  if (!fs::exists(real)) GTEST_SKIP() << "needs COLMAP at " << real;
  const fs::path wrapper = w_.root / "bin" / "colmap-two-images";
  WriteExecutable(
      wrapper,
      "#!/bin/sh\nset -e\n\"" + real.string() + "\" \"$@\"\n" + R"SH(
[ "$1" = mapper ] || exit 0
out=""; previous=""
for argument in "$@"; do
  [ "$previous" = "--output_path" ] && out="$argument"
  previous="$argument"
done
tail -n +3 "$(dirname "$out")/image_list.txt" > "$out/delete.txt"
for model in "$out"/*/; do
)SH" + "  \"" +
          real.string() + "\"" +
          R"SH( image_deleter --input_path "$model" --output_path "$model" --image_names_path "$out/delete.txt"
done
)SH");
  const auto result = Reconstruct({"--set", "reconstruct.colmap=" + wrapper.string(), "--set",
                                   "reconstruct.max_image_size=640"});
  ExpectOneLineError(result, {"only 2 of 4 photos registered", "reconstruct.min_registered",
                              "not registered: view_006.png, view_007.png"});
  ExpectReconstructFailedCleanly();
}

// -------------------------------------------------------- black-box model --

// A black-box model: a shell script that writes the tiny octahedron
// stretched by its two parameters a and b, and from its second call on (the
// first is when headfit loads the model) does `misbehave` first.
fs::path WriteBlackBox(const fs::path& dir, const std::string& misbehave) {
  WriteText(dir / "base.obj", kTinyBase);
  WriteExecutable(dir / "generate.sh", std::string(R"SH(#!/bin/sh
dir=$(dirname "$0")
calls=$(cat "$dir/calls" 2>/dev/null || echo 0)
echo $((calls + 1)) > "$dir/calls"
if [ "$calls" -ge 1 ]; then
)SH") + (misbehave.empty() ? ":" : misbehave) +
                                           R"SH(
fi
value() { awk -F': ' -v key="\"$1\"" '$1 ~ key { gsub(",", "", $2); print $2; exit }' "$HEADFIT_PARAMS"; }
awk -v a="$(value a)" -v b="$(value b)" 'BEGIN {
  printf "v %.9f 0 0\nv %.9f 0 0\nv 0 %.9f 0\nv 0 %.9f 0\nv 0 0 1\nv 0 0 -1\n", 1 + a, -1 - a, 1 + b, -1 - b
}' > "$HEADFIT_OUTPUT"
grep '^f' "$dir/base.obj" >> "$HEADFIT_OUTPUT"
)SH");
  WriteText(dir / "model.json", R"({"type": "command", "name": "flaky",
    "command": ["./generate.sh"], "timeout_s": 2,
    "params": [{"name": "a", "min": 0, "max": 1, "neutral": 0.5},
               {"name": "b", "min": 0, "max": 1, "neutral": 0.5}]})");
  return dir;
}

// Standalone fit with the black box; the earlier fit outputs in OUT stay.
ProcessResult FitBlackBox(const fs::path& model, const fs::path& out) {
  return Headfit({"fit", "--model", (model / "model.json").string(), "--calibrated",
                  (model / "base.obj").string(), "-o", out.string(), "-q"});
}

class BlackBoxFaultTest : public ::testing::Test {
 protected:
  // One good fit for the suite; each test starts from a copy of its outputs.
  static void SetUpTestSuite() {
    good_root_ = new fs::path(testing::MakeTempDir("robust-blackbox-good"));
    good_result_ = new ProcessResult(
        FitBlackBox(WriteBlackBox(*good_root_ / "good", ""), *good_root_ / "out"));
  }
  static void TearDownTestSuite() {
    delete good_root_;
    delete good_result_;
  }
  void SetUp() override {
    ASSERT_EQ(good_result_->exit_code, 0) << good_result_->err;
    root_ = testing::MakeTempDir(std::string("robust-blackbox-") +
                                 ::testing::UnitTest::GetInstance()->current_test_info()->name());
    out_ = root_ / "out";
    fs::copy(*good_root_ / "out", out_, fs::copy_options::recursive);
    before_ = HashTree(out_);
  }
  static fs::path* good_root_;
  static ProcessResult* good_result_;
  void ExpectFitFails(const std::string& misbehave, const std::vector<std::string>& mentions) {
    const fs::path model =
        WriteBlackBox(root_ / ("bad-" + std::to_string(++bad_models_)), misbehave);
    const auto result = FitBlackBox(model, out_);
    ExpectOneLineError(result, mentions);
    EXPECT_EQ(HashTree(out_), before_);
    ExpectWorkspaceClean(out_);
    // The scratch folders of the calls are gone.
    for (const auto& entry : fs::directory_iterator(fs::temp_directory_path())) {
      const std::string name = entry.path().filename().string();
      EXPECT_NE(name.rfind("headfit-cmd-" + std::to_string(result.pid) + "-", 0), 0u) << name;
    }
  }
  fs::path root_, out_;
  Hashes before_;
  int bad_models_ = 0;
};

fs::path* BlackBoxFaultTest::good_root_ = nullptr;
ProcessResult* BlackBoxFaultTest::good_result_ = nullptr;

TEST_F(BlackBoxFaultTest, Hangs) {
  const auto start = std::chrono::steady_clock::now();
  ExpectFitFails("  echo $$ > \"$dir/hung.pid\"\n  exec sleep 120",
                 {"did not finish within 2 s", "timeout_s", "model.command_timeout_s"});
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(), 30);
  const pid_t hung = std::stoi(ReadBytes(root_ / "bad-1" / "hung.pid"));
  for (int i = 0; i < 100 && ProcessAlive(hung); ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  EXPECT_FALSE(ProcessAlive(hung)) << "the hung program was not killed";
}

TEST_F(BlackBoxFaultTest, CrashesOrWritesGarbage) {
  ExpectFitFails("  echo 'generator: out of cheese' >&2\n  kill -SEGV $$",
                 {"model flaky", "generate.sh failed with signal 11", "out of cheese"});
  ExpectFitFails("  echo 'v 1 2 banana' > \"$HEADFIT_OUTPUT\"\n  exit 0",
                 {"model flaky", "wrote a bad mesh", "bad vertex coordinate 'banana'"});
}

TEST_F(BlackBoxFaultTest, ReturnsAnotherTopology) {
  ExpectFitFails("  head -n 5 \"$dir/base.obj\" > \"$HEADFIT_OUTPUT\"\n  exit 0",
                 {"model flaky", "wrote 5 vertices, the first run 6", "same vertices and faces"});
  // The same vertex count, other faces.
  ExpectFitFails("  sed 's/^f 1 3 5$/f 1 5 3/' \"$dir/base.obj\" > \"$HEADFIT_OUTPUT\"\n  exit 0",
                 {"model flaky", "faces differ from the first run"});
}

}  // namespace
}  // namespace headfit
