#include "core/markup.h"

#include <gtest/gtest.h>

namespace headfit {
namespace {

TEST(EscapeMarkupTest, ReplacesEveryMarkupCharacter) {
  EXPECT_EQ(EscapeMarkup("a<b>&\"c\"'d'"), "a&lt;b&gt;&amp;&quot;c&quot;&apos;d&apos;");
  EXPECT_EQ(EscapeMarkup("plain text / 1.5 mm"), "plain text / 1.5 mm");
  EXPECT_EQ(EscapeMarkup(""), "");
  // Already escaped text is escaped again, not passed through.
  EXPECT_EQ(EscapeMarkup("&amp;"), "&amp;amp;");
}

}  // namespace
}  // namespace headfit
