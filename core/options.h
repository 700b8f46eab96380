// Options declared once, the way COLMAP's OptionManager registers them: an
// XxxOptions struct keeps each option's default in its member initialiser,
// and its OptionSchema names the option's config key, its valid values and
// one line of documentation. From the one schema follow reading a Config
// (Read), the per-option part of Check() (CheckValues), and the shipped
// configs/default.yaml (WriteOptionsYaml; a test fails when the file is not
// what the schemas write, so `XxxOptions{}` is what `headfit run` uses).
//
// A field is named by a pointer to member or, for a field of a nested
// struct, by a callable returning a reference to it:
//
//   OptionSchema<CalibrateOptions>("calibrate")
//       .Number("min_points", &CalibrateOptions::min_points, Range::AtLeast(0), "...")
//       .Number("icp_iterations", [](auto& o) -> auto& { return o.icp.iterations; },
//               Range::AtLeast(1), "...");
//
// Checks that relate several options stay in the struct's own Check().
#ifndef HEADFIT_CORE_OPTIONS_H_
#define HEADFIT_CORE_OPTIONS_H_

#include <cmath>
#include <filesystem>
#include <functional>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "core/config.h"
#include "core/error.h"

namespace headfit {

// The valid values of a number: an interval, either end open or unbounded.
class Range {
 public:
  static Range Any() { return Range(); }
  static Range AtLeast(double min) { return Range(min, kInf, false, false); }
  static Range Above(double min) { return Range(min, kInf, true, false); }
  static Range AtMost(double max) { return Range(-kInf, max, false, false); }
  static Range Closed(double min, double max) { return Range(min, max, false, false); }
  static Range RightOpen(double min, double max) { return Range(min, max, false, true); }
  static Range LeftOpen(double min, double max) { return Range(min, max, true, false); }
  static Range Open(double min, double max) { return Range(min, max, true, true); }

  bool Contains(double value) const;
  // "in [0, 1)", ">= 1", "> 0", or "" for Any().
  std::string Describe() const;

 private:
  static constexpr double kInf = std::numeric_limits<double>::infinity();
  Range() = default;
  Range(double min, double max, bool min_open, bool max_open)
      : min_(min), max_(max), min_open_(min_open), max_open_(max_open) {}
  double min_ = -kInf;
  double max_ = kInf;
  bool min_open_ = false;
  bool max_open_ = false;
};

// One option as the documentation and default.yaml show it.
struct OptionInfo {
  std::string key;  // within its section
  nlohmann::json default_value;
  std::string values;  // the valid values ("in [0, 1)", "one of a, b"), may be empty
  std::string doc;
};

// What every schema offers without its struct type: the generated YAML and
// `headfit options` list schemas of different structs together.
class OptionList {
 public:
  virtual ~OptionList() = default;
  virtual const std::string& section() const = 0;
  virtual std::vector<OptionInfo> Describe() const = 0;
};

namespace options_internal {

// A pointer to member becomes a callable like the nested-field lambdas.
template <typename Access>
auto FieldOf(Access access) {
  if constexpr (std::is_member_object_pointer_v<Access>) {
    return [access](auto& o) -> auto& { return o.*access; };
  } else {
    return access;
  }
}

std::string DescribeChoices(const std::vector<std::string>& choices);
bool Contains(const std::vector<std::string>& names, const std::string& name);

}  // namespace options_internal

template <typename Options>
class OptionSchema : public OptionList {
 public:
  explicit OptionSchema(std::string section) : section_(std::move(section)) {}

  // An int, long long or double field; doubles must also be finite.
  template <typename Access>
  OptionSchema& Number(std::string key, Access access, Range range, std::string doc);
  template <typename Access>
  OptionSchema& Flag(std::string key, Access access, std::string doc);
  // A string field; an empty `choices` takes any string.
  template <typename Access>
  OptionSchema& Text(std::string key, Access access, std::vector<std::string> choices,
                     std::string doc);
  // A std::vector<double> field, each element in `range`.
  template <typename Access>
  OptionSchema& NumberList(std::string key, Access access, Range range, std::string doc);
  // A std::vector<std::string> field.
  template <typename Access>
  OptionSchema& TextList(std::string key, Access access, std::string doc);
  // A std::map<std::string, double> field written as a section of
  // name: number. Only `names` are valid; default.yaml lists each of them
  // with `unset_value` unless the struct's default sets it.
  template <typename Access>
  OptionSchema& NumberMap(std::string key, Access access, std::vector<std::string> names,
                          double unset_value, Range range, std::string doc);

  // The options of a nested struct field, declared by its own schema (of the
  // same config section): its entries join this schema's, in place.
  template <typename Access, typename Sub>
  OptionSchema& Nested(Access access, const OptionSchema<Sub>& sub);

  // Sets every declared field of `options` from `config` (InputError naming
  // the key on a wrong type); fields not declared here are left alone.
  void Read(const Config& config, Options* options) const {
    for (const Entry& entry : entries_) entry.read(config, options);
  }
  // InputError("option '<section>.<key>': must be ...") for the first
  // declared field outside its valid values.
  void CheckValues(const Options& options) const {
    for (const Entry& entry : entries_) entry.check(options);
  }

  // {key: value} of every declared field of `options`.
  nlohmann::json Values(const Options& options) const {
    nlohmann::json values = nlohmann::json::object();
    for (const Entry& entry : entries_) values[entry.key] = entry.value(options);
    return values;
  }

  const std::string& section() const override { return section_; }
  std::vector<OptionInfo> Describe() const override {
    const Options defaults{};
    std::vector<OptionInfo> infos;
    for (const Entry& entry : entries_) {
      infos.push_back({entry.key, entry.value(defaults), entry.values, entry.doc});
    }
    return infos;
  }

 private:
  struct Entry {
    std::string key;
    std::string values;
    std::string doc;
    std::function<void(const Config&, Options*)> read;
    std::function<void(const Options&)> check;
    std::function<nlohmann::json(const Options&)> value;
  };

  template <typename>
  friend class OptionSchema;

  std::string FullKey(const std::string& key) const { return section_ + "." + key; }

  template <typename Field>
  void Add(std::string key, Field field, std::string values, std::string doc,
           std::function<void(const Config&, Options*)> read,
           std::function<void(const Options&)> check) {
    Entry entry;
    entry.key = std::move(key);
    entry.values = std::move(values);
    entry.doc = std::move(doc);
    entry.read = std::move(read);
    entry.check = std::move(check);
    using T = std::decay_t<decltype(field(std::declval<const Options&>()))>;
    if constexpr (!std::is_same_v<T, std::filesystem::path>) {
      entry.value = [field](const Options& o) { return nlohmann::json(field(o)); };
    }
    entries_.push_back(std::move(entry));
  }

  std::string section_;
  std::vector<Entry> entries_;
};

// ---- implementation of the templates -------------------------------------

template <typename Options>
template <typename Access>
OptionSchema<Options>& OptionSchema<Options>::Number(std::string key, Access access, Range range,
                                                     std::string doc) {
  auto field = options_internal::FieldOf(access);
  using T = std::decay_t<decltype(field(std::declval<Options&>()))>;
  static_assert(std::is_arithmetic_v<T> && !std::is_same_v<T, bool>,
                "Number() needs an int, long long or double field");
  const std::string full = FullKey(key);
  auto read = [field, full](const Config& config, Options* o) {
    if constexpr (std::is_same_v<T, int>) {
      field(*o) = config.GetInt(full);
    } else {
      // long long counts (pixels) and doubles: the config stores both as numbers.
      field(*o) = static_cast<T>(config.GetDouble(full));
    }
  };
  auto check = [field, full, range](const Options& o) {
    const double value = static_cast<double>(field(o));
    CheckOption(std::isfinite(value) && range.Contains(value), full,
                "must be " + (range.Describe().empty() ? "finite" : range.Describe()));
  };
  Add(std::move(key), field, range.Describe(), std::move(doc), read, check);
  return *this;
}

template <typename Options>
template <typename Access>
OptionSchema<Options>& OptionSchema<Options>::Flag(std::string key, Access access,
                                                   std::string doc) {
  auto field = options_internal::FieldOf(access);
  const std::string full = FullKey(key);
  auto read = [field, full](const Config& config, Options* o) { field(*o) = config.GetBool(full); };
  Add(std::move(key), field, "", std::move(doc), read, [](const Options&) {});
  return *this;
}

template <typename Options>
template <typename Access>
OptionSchema<Options>& OptionSchema<Options>::Text(std::string key, Access access,
                                                   std::vector<std::string> choices,
                                                   std::string doc) {
  auto field = options_internal::FieldOf(access);
  const std::string full = FullKey(key);
  const std::string values = options_internal::DescribeChoices(choices);
  // A std::string or a std::filesystem::path.
  auto text = [field](const Options& o) { return std::string(field(o)); };
  auto read = [field, full](const Config& config, Options* o) {
    field(*o) = config.GetString(full);
  };
  auto check = [text, full, choices, values](const Options& o) {
    CheckOption(choices.empty() || options_internal::Contains(choices, text(o)), full,
                "must be " + values + ", not '" + text(o) + "'");
  };
  Add(std::move(key), field, values, std::move(doc), read, check);
  entries_.back().value = [text](const Options& o) { return nlohmann::json(text(o)); };
  return *this;
}

template <typename Options>
template <typename Access>
OptionSchema<Options>& OptionSchema<Options>::NumberList(std::string key, Access access,
                                                         Range range, std::string doc) {
  auto field = options_internal::FieldOf(access);
  const std::string full = FullKey(key);
  auto read = [field, full](const Config& config, Options* o) {
    field(*o) = config.GetDoubleList(full);
  };
  auto check = [field, full, range](const Options& o) {
    for (const double value : field(o)) {
      CheckOption(
          std::isfinite(value) && range.Contains(value), full,
          "every value must be " + (range.Describe().empty() ? "finite" : range.Describe()));
    }
  };
  const std::string values = range.Describe().empty() ? "" : "each " + range.Describe();
  Add(std::move(key), field, values, std::move(doc), read, check);
  return *this;
}

template <typename Options>
template <typename Access>
OptionSchema<Options>& OptionSchema<Options>::TextList(std::string key, Access access,
                                                       std::string doc) {
  auto field = options_internal::FieldOf(access);
  const std::string full = FullKey(key);
  auto read = [field, full](const Config& config, Options* o) {
    field(*o) = config.GetStringList(full);
  };
  Add(std::move(key), field, "", std::move(doc), read, [](const Options&) {});
  return *this;
}

template <typename Options>
template <typename Access>
OptionSchema<Options>& OptionSchema<Options>::NumberMap(std::string key, Access access,
                                                        std::vector<std::string> names,
                                                        double unset_value, Range range,
                                                        std::string doc) {
  auto field = options_internal::FieldOf(access);
  const std::string full = FullKey(key);
  auto read = [field, full, section_name = section_, name = key](const Config& config, Options* o) {
    const nlohmann::json section =
        config.Section(section_name).value(name, nlohmann::json::object());
    if (!section.is_null() && !section.is_object()) {
      throw InputError("option '" + full + "' must be a section (name: number)");
    }
    auto& map = field(*o);
    map.clear();
    for (auto it = section.begin(); section.is_object() && it != section.end(); ++it) {
      if (!it.value().is_number()) {
        throw InputError("option '" + full + "." + it.key() + "' must be a number");
      }
      map[it.key()] = it.value().template get<double>();
    }
  };
  auto check = [field, full, names, range](const Options& o) {
    for (const auto& [name, value] : field(o)) {
      CheckOption(options_internal::Contains(names, name), full + "." + name,
                  "unknown name \"" + name +
                      "\" (known: " + options_internal::DescribeChoices(names) + ")");
      CheckOption(std::isfinite(value) && range.Contains(value), full + "." + name,
                  "must be " + (range.Describe().empty() ? "finite" : range.Describe()));
    }
  };
  Entry entry;
  entry.key = std::move(key);
  entry.values = "names " + options_internal::DescribeChoices(names) +
                 (range.Describe().empty() ? "" : ", each " + range.Describe());
  entry.doc = std::move(doc);
  entry.read = read;
  entry.check = check;
  entry.value = [field, names, unset_value](const Options& o) {
    nlohmann::json section = nlohmann::json::object();
    for (const std::string& name : names) {
      const auto& map = field(o);
      const auto it = map.find(name);
      section[name] = it == map.end() ? unset_value : it->second;
    }
    return section;
  };
  entries_.push_back(std::move(entry));
  return *this;
}

template <typename Options>
template <typename Access, typename Sub>
OptionSchema<Options>& OptionSchema<Options>::Nested(Access access, const OptionSchema<Sub>& sub) {
  auto field = options_internal::FieldOf(access);
  for (const auto& sub_entry : sub.entries_) {
    Entry entry;
    entry.key = sub_entry.key;
    entry.values = sub_entry.values;
    entry.doc = sub_entry.doc;
    entry.read = [field, read = sub_entry.read](const Config& config, Options* o) {
      read(config, &field(*o));
    };
    entry.check = [field, check = sub_entry.check](const Options& o) { check(field(o)); };
    entry.value = [field, value = sub_entry.value](const Options& o) { return value(field(o)); };
    entries_.push_back(std::move(entry));
  }
  return *this;
}

// An XxxOptions read from `config` by its Schema() and checked: the body of
// every FromConfig().
template <typename Options>
Options ReadOptions(const Config& config) {
  Options options;
  Options::Schema().Read(config, &options);
  options.Check();
  return options;
}

// configs/default.yaml as the schemas declare it: `header` (comment lines),
// then per section (in the order of first appearance in `lists`) each
// option's documentation as a comment and its default.
std::string WriteOptionsYaml(const std::vector<const OptionList*>& lists,
                             const std::map<std::string, std::string>& section_docs,
                             const std::string& header);

// One YAML scalar or flow list for a default value (doubles keep a decimal
// point, so the config layer types them as numbers, not integers).
std::string OptionValueYaml(const nlohmann::json& value);

}  // namespace headfit

#endif  // HEADFIT_CORE_OPTIONS_H_
