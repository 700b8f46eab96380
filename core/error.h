// Error types shared by every module.
//
// Two failure modes, as in COLMAP: internal invariants are CHECKed (a bug),
// while anything a user can get wrong (a file, an option, a photo) throws one
// of these with a message that names the file or key and the problem.
#ifndef HEADFIT_CORE_ERROR_H_
#define HEADFIT_CORE_ERROR_H_

#include <stdexcept>
#include <string>

namespace headfit {

// Invalid user input: a bad file, option or argument. The message names it.
class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// A stage could not produce its outputs (e.g. an external tool failed).
class StageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// A feature that a later issue will build; never pretends to work.
class NotImplementedError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace headfit

#endif  // HEADFIT_CORE_ERROR_H_
