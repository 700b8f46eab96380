// Small order statistics shared by the stages.
#ifndef HEADFIT_CORE_STATISTICS_H_
#define HEADFIT_CORE_STATISTICS_H_

#include <algorithm>
#include <optional>
#include <vector>

namespace headfit {

// The element at index size / 2 of the sorted values: the median for an odd
// count, the larger of the two middle values for an even one (no
// interpolation, so it is always one of the values); nullopt when empty.
inline std::optional<double> UpperMedian(std::vector<double> values) {
  if (values.empty()) return std::nullopt;
  const auto middle = values.begin() + static_cast<std::ptrdiff_t>(values.size() / 2);
  std::nth_element(values.begin(), middle, values.end());
  return *middle;
}

}  // namespace headfit

#endif  // HEADFIT_CORE_STATISTICS_H_
