#include "core/options.h"

#include <charconv>
#include <sstream>

namespace headfit {
namespace {

// Shortest text that reads back as the same double. As a YAML value it keeps
// a decimal point (1.0, 1.0e-10), so the config layer types it as a number;
// in a range's description it reads like the bound's own text (1, 1e6).
std::string ShortestNumber(double value) {
  char buffer[64];
  const auto result = std::to_chars(buffer, buffer + sizeof(buffer), value);
  return std::string(buffer, result.ptr);
}

std::string YamlNumber(double value) {
  std::string text = ShortestNumber(value);
  const size_t e = text.find('e');
  if (text.find('.') == std::string::npos) {
    text.insert(e == std::string::npos ? text.size() : e, ".0");
  }
  return text;
}

std::string BoundNumber(double value) {
  std::string text = ShortestNumber(value);
  const size_t e = text.find("e+");
  if (e != std::string::npos) {
    size_t digits = e + 2;
    while (digits + 1 < text.size() && text[digits] == '0') ++digits;
    text = text.substr(0, e + 1) + text.substr(digits);
  }
  return text;
}

// `text` as comment lines of at most `width` characters after `indent`.
std::string CommentLines(const std::string& text, const std::string& indent, size_t width) {
  std::string out;
  std::istringstream words(text);
  std::string word;
  std::string line;
  while (words >> word) {
    if (!line.empty() && line.size() + 1 + word.size() > width) {
      out += indent + "# " + line + "\n";
      line.clear();
    }
    line += (line.empty() ? "" : " ") + word;
  }
  if (!line.empty()) out += indent + "# " + line + "\n";
  return out;
}

}  // namespace

bool Range::Contains(double value) const {
  if (std::isnan(value)) return false;
  const bool above = min_open_ ? value > min_ : value >= min_;
  const bool below = max_open_ ? value < max_ : value <= max_;
  return above && below;
}

std::string Range::Describe() const {
  const bool has_min = std::isfinite(min_);
  const bool has_max = std::isfinite(max_);
  if (!has_min && !has_max) return "";
  if (!has_max) return std::string(min_open_ ? "> " : ">= ") + BoundNumber(min_);
  if (!has_min) return std::string(max_open_ ? "< " : "<= ") + BoundNumber(max_);
  return std::string("in ") + (min_open_ ? "(" : "[") + BoundNumber(min_) + ", " +
         BoundNumber(max_) + (max_open_ ? ")" : "]");
}

namespace options_internal {

std::string DescribeChoices(const std::vector<std::string>& choices) {
  if (choices.empty()) return "";
  std::string text = choices.size() == 1 ? "" : "one of ";
  for (size_t i = 0; i < choices.size(); ++i) {
    text += (i == 0 ? "" : ", ") + choices[i];
  }
  return text;
}

bool Contains(const std::vector<std::string>& names, const std::string& name) {
  for (const std::string& n : names) {
    if (n == name) return true;
  }
  return false;
}

}  // namespace options_internal

std::string OptionValueYaml(const nlohmann::json& value) {
  if (value.is_boolean()) return value.get<bool>() ? "true" : "false";
  if (value.is_number_integer()) return std::to_string(value.get<long long>());
  if (value.is_number()) return YamlNumber(value.get<double>());
  if (value.is_string()) return value.dump();  // a JSON string is a double-quoted YAML one
  if (value.is_array()) {
    std::string text = "[";
    for (size_t i = 0; i < value.size(); ++i) {
      text += (i == 0 ? "" : ", ") + OptionValueYaml(value[i]);
    }
    return text + "]";
  }
  return "null";
}

std::string WriteOptionsYaml(const std::vector<const OptionList*>& lists,
                             const std::map<std::string, std::string>& section_docs,
                             const std::string& header) {
  constexpr size_t kWidth = 76;
  std::string out = CommentLines(header, "", kWidth + 2);
  std::vector<std::string> sections;
  for (const OptionList* list : lists) {
    if (!options_internal::Contains(sections, list->section())) {
      sections.push_back(list->section());
    }
  }
  for (const std::string& section : sections) {
    out += "\n";
    const auto doc = section_docs.find(section);
    if (doc != section_docs.end()) out += CommentLines(doc->second, "", kWidth + 2);
    out += section + ":\n";
    for (const OptionList* list : lists) {
      if (list->section() != section) continue;
      for (const OptionInfo& info : list->Describe()) {
        std::string doc_line = info.doc;
        if (!info.values.empty()) doc_line += " (" + info.values + ")";
        out += CommentLines(doc_line, "  ", kWidth);
        if (info.default_value.is_object()) {
          out += "  " + info.key + ":\n";
          for (auto it = info.default_value.begin(); it != info.default_value.end(); ++it) {
            out += "    " + it.key() + ": " + OptionValueYaml(it.value()) + "\n";
          }
        } else {
          out += "  " + info.key + ": " + OptionValueYaml(info.default_value) + "\n";
        }
      }
    }
  }
  return out;
}

}  // namespace headfit
