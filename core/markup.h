// Escaping text for XML and HTML (the LAD archetype export, the report).
#ifndef HEADFIT_CORE_MARKUP_H_
#define HEADFIT_CORE_MARKUP_H_

#include <string>

namespace headfit {

// `text` with & < > " ' replaced by their entities: safe in element content
// and in attribute values quoted either way, in XML and in HTML5.
std::string EscapeMarkup(const std::string& text);

}  // namespace headfit

#endif  // HEADFIT_CORE_MARKUP_H_
