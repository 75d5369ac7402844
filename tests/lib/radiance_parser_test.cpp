#include "rod/scene/radiance_parser.h"

#include <gtest/gtest.h>

namespace rod {
namespace {

TEST(RadianceParser, Smoke) {
  auto s = parse_radiance_text("void plastic red 0 0 5 1 0 0 0 0\nred sphere b 0 0 4 0 0 0 1\n", "t.rad", {});
  ASSERT_TRUE(s) << s.error().message;
  EXPECT_EQ(s->objects.size(), 2u);
}

}  // namespace
}  // namespace rod
