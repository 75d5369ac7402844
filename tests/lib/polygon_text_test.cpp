// Radiance's polygon fonts and text layout (font.c, text.c) against positions worked out
// by hand from the rules their comments state; malformed font files refused with
// file:line.
#include <gtest/gtest.h>

#include <memory>

#include "rod/scene/polygon_text.h"

namespace rod {
namespace {

// A: a box 64..192 wide, the full height. B: a narrow box 100..150. '.': 20..60 by 0..40,
// which lies left of and below 128. ' ': no vertices. O: a ring, its hole cut by a seam.
constexpr const char* kFont = R"(# a test font
32 0
65 4   64 0  192 0  192 255  64 255
66 4  100 0  150 0  150 255  100 255
46 4   20 0   60 0   60 40    20 40
79 10  20 20  230 20  230 230  20 230  20 20
       60 60  60 190  190 190  190 60  60 60
)";

std::shared_ptr<const PolygonFont> test_font() {
  auto font = PolygonFont::parse(kFont, "test.fnt");
  EXPECT_TRUE(font) << font.error().message;
  return font ? std::make_shared<const PolygonFont>(std::move(*font)) : nullptr;
}

TextBlock block(std::vector<std::string> lines, std::optional<double> spacing) {
  auto t = TextBlock::make(test_font(), std::move(lines), {0, 0, 0}, {1, 0, 0}, {0, -1, 0}, spacing);
  EXPECT_TRUE(t) << t.error().message;
  return std::move(*t);
}

TEST(PolygonFont, KeepsFontcsExtentsAndMeanWidth) {
  const auto font = test_font();
  ASSERT_NE(font, nullptr);
  const Glyph* a = font->glyph('A');
  ASSERT_NE(a, nullptr);
  EXPECT_EQ(a->left, 64);
  EXPECT_EQ(a->right, 192);
  EXPECT_EQ(a->bottom, 0);
  EXPECT_EQ(a->top, 255);
  // The extent starts at 128: the full stop's reaches 128 to the right and up.
  const Glyph* dot = font->glyph('.');
  ASSERT_NE(dot, nullptr);
  EXPECT_EQ(dot->left, 20);
  EXPECT_EQ(dot->right, 128);
  EXPECT_EQ(dot->top, 128);
  EXPECT_TRUE(font->glyph(' ')->blank());
  EXPECT_EQ(font->glyph('z'), nullptr);
  EXPECT_EQ(font->glyph(0), nullptr);
  // Widths 128 (A), 50 (B), 108 ('.'), 210 (O); the space has none: 496 / 4 = 124.
  EXPECT_EQ(font->mean_width(), 124);
}

TEST(PolygonFont, FillsEvenOddAndKeepsToTheExtent) {
  const auto font = test_font();
  ASSERT_NE(font, nullptr);
  const Glyph* o = font->glyph('O');
  EXPECT_TRUE(o->covers(40.5, 125.5));    // in the ring
  EXPECT_FALSE(o->covers(125.5, 125.5));  // in the hole
  EXPECT_FALSE(o->covers(10.5, 125.5));   // outside
  EXPECT_TRUE(font->glyph('A')->covers(64.0, 0.0));
  EXPECT_FALSE(font->glyph('A')->covers(192.0, 100.0));  // [left, right)
  EXPECT_FALSE(font->glyph(' ')->covers(128, 128));
}

TEST(PolygonFont, MalformedFilesAreRefusedWithFileAndLine) {
  const std::pair<const char*, const char*> cases[] = {
      {"65 0\n65 0\n", "test.fnt:2: duplicate character 65"},
      {"\n\n0 0\n", "test.fnt:3: illegal character 0"},
      {"256 0\n", "test.fnt:1: illegal character 256"},
      {"65 -1\n", "test.fnt:1: character 65: bad number of vertices"},
      {"65 32001\n", "test.fnt:1: character 65: bad number of vertices"},
      {"65 2\n1 2\n3 300\n", "test.fnt:3: character 65: bad vertex 2 of 2"},
      {"65 2 1 2 3", "test.fnt:1: character 65: bad vertex 2 of 2"},  // the file ends
      {"65 2 1 2 3 4x\n", "test.fnt:1: \"4x\" is not an integer"},
      {"# c\n65 1 1#2", "test.fnt:2: character 65: bad vertex 1 of 1"},
      {"65 99999999999999999999\n", "test.fnt:1: \"99999999999999999999\" is not an integer"},
  };
  for (const auto& [text, message] : cases) {
    SCOPED_TRACE(text);
    auto font = PolygonFont::parse(text, "test.fnt");
    ASSERT_FALSE(font);
    EXPECT_NE(font.error().message.find(message), std::string::npos) << font.error().message;
  }
  EXPECT_TRUE(PolygonFont::parse("# only a comment\n", "test.fnt"));
  EXPECT_TRUE(PolygonFont::parse("65 1 +1 2", "test.fnt"));  // atoi's sign
}

// Without a spacing argument every character with a glyph takes one cell of 255.
TEST(TextBlock, UniformSpacingGivesEachGlyphOneCell) {
  EXPECT_EQ(block({"AzB."}, std::nullopt).starts(0), (std::vector<int>{0, 255, 255, 510, 765}));
}

// Squeezed by 51 (spacing -0.2): half of it either side of a glyph's ink, so
// origin(A) = 25 + 25 - 64 = -14; B follows A's right edge: 192 + 25 + 25 - 100 = 142
// further; the line ends 150 + 50 past B's origin. A space is the mean width (124) wide; a
// character without a glyph takes no room, before the first glyph or after it.
TEST(TextBlock, SqueezedSpacingPutsInkAGivenDistanceApart) {
  EXPECT_EQ(block({"AB"}, -0.2).starts(0), (std::vector<int>{-14, 128, 328}));
  // A, then the space at A's right edge + 25 = 203, then B at 203 + 124 + 25 - 100.
  EXPECT_EQ(block({"A B"}, -0.2).starts(0), (std::vector<int>{-14, 203, 252, 452}));
  EXPECT_EQ(block({"zA"}, -0.2).starts(0), (std::vector<int>{0, -14, 228}));
  EXPECT_EQ(block({"AzB"}, -0.2).starts(0), (std::vector<int>{-14, 203, 128, 328}));
}

// Proportional (spacing 0.2, 51): squeezed, then each run is given (mean width + 51) = 175
// per character, the change shared out: "AB" squeezed spans 142 + 200 = 342 after A's
// origin, proportional 350, so each advance grows by 4. After three spaces or more the
// next run starts on its own: B of "A    B" stands 5 x 175 after A, as in a column.
TEST(TextBlock, ProportionalSpacingGivesRunsTheMeanWidthAndKeepsColumns) {
  EXPECT_EQ(block({"AB"}, 0.2).starts(0), (std::vector<int>{-14, 132, 336}));
  const std::vector<int> columns = block({"A    B"}, 0.2).starts(0);
  ASSERT_EQ(columns.size(), 7u);
  EXPECT_EQ(columns[5], -14 + 5 * 175);
  EXPECT_EQ(columns[6], -14 + 6 * 175);
  // Two spaces are not a column: the run goes on to B, 6 characters of 175 with it.
  const std::vector<int> words = block({"A  B"}, 0.2).starts(0);
  EXPECT_EQ(words.back(), -14 + 4 * 175);
}

// A line is cut at 511 bytes, as Radiance's buffer holds it.
TEST(TextBlock, ALineIsCutAt511Bytes) {
  EXPECT_EQ(block({std::string(600, 'A')}, std::nullopt).starts(0).size(), 512u);
  EXPECT_EQ(block({std::string(600, 'A')}, std::nullopt).starts(0).back(), 511 * 255);
}

// A point's place: `across` in steps of the right vector, `below` in lines. Without a
// spacing argument a step is one cell; with one, the mean width plus the spacing.
TEST(TextBlock, APointIsInsideACharacterOfItsLine) {
  const TextBlock t = block({"A", "zB"}, std::nullopt);
  EXPECT_TRUE(t.covers(0.5, 0.5));     // A's box: x 127.5
  EXPECT_FALSE(t.covers(0.1, 0.5));    // left of A's ink
  EXPECT_FALSE(t.covers(1.5, 0.5));    // past the first line's end
  EXPECT_TRUE(t.covers(0.5, 1.5));     // B, the 'z' taking no room
  EXPECT_FALSE(t.covers(0.5, 2.5));    // no third line
  EXPECT_FALSE(t.covers(-0.5, 0.5));
  EXPECT_FALSE(t.covers(0.5, -0.5));
  // Through a plane: right (2, 0, 0), down (0, 0, -3) from (1, 1, 1).
  auto placed = TextBlock::make(test_font(), {"A"}, {1, 1, 1}, {2, 0, 0}, {0, 0, -3}, std::nullopt);
  ASSERT_TRUE(placed);
  EXPECT_TRUE(placed->covers(Vec3d{1 + 2 * 0.5, 7, 1 - 3 * 0.5}));
  EXPECT_FALSE(placed->covers(Vec3d{1 + 2 * 0.1, 7, 1 - 3 * 0.5}));
  // With spacing 0: a step is the mean width (124), the cells still 255.
  const TextBlock narrow = block({"AA"}, 0.0);
  EXPECT_TRUE(narrow.covers((255 + 128) / 124.0, 0.5));  // the second A's middle
}

// A slanted down vector (italics): the dual basis counts steps along each vector.
TEST(TextBlock, ASlantedDownVectorShearsTheText) {
  auto t = TextBlock::make(test_font(), {"A"}, {0, 0, 0}, {1, 0, 0}, {0.5, -1, 0}, std::nullopt);
  ASSERT_TRUE(t);
  // Half a line down and half a step across: the point 0.5 * right + 0.5 * down.
  EXPECT_TRUE(t->covers(Vec3d{0.5 + 0.25, -0.5, 0}));
  EXPECT_FALSE(t->covers(Vec3d{0.5 + 0.25 + 0.4, -0.5, 0}));  // A ends at 192/255
}

TEST(TextBlock, ParallelZeroOrOverflowingVectorsAndWildSpacingAreRefused) {
  EXPECT_FALSE(TextBlock::make(test_font(), {"A"}, {0, 0, 0}, {1, 0, 0}, {2, 0, 0}, std::nullopt));
  EXPECT_FALSE(TextBlock::make(test_font(), {"A"}, {0, 0, 0}, {0, 0, 0}, {0, 1, 0}, std::nullopt));
  EXPECT_FALSE(TextBlock::make(test_font(), {"A"}, {0, 0, 0}, {1, 0, 0}, {0, 1e300, 1e300}, std::nullopt));
  EXPECT_FALSE(TextBlock::make(test_font(), {"A"}, {0, 0, 0}, {1, 0, 0}, {0, 1, 0}, 1e9));
}

// fgets() into 512 bytes: 511 at a time; the newline dropped; a NUL ends the line.
TEST(TextFile, LinesAreReadAsFgetsReadsThem) {
  EXPECT_EQ(text_file_lines("one\ntwo\n"), (std::vector<std::string>{"one", "two"}));
  EXPECT_EQ(text_file_lines("one\n\nthree"), (std::vector<std::string>{"one", "", "three"}));
  EXPECT_EQ(text_file_lines("a\0b\nc"), (std::vector<std::string>{"a"}));  // the literal ends at NUL
  const std::string text = std::string(std::string_view("a\0b\nc", 5));
  EXPECT_EQ(text_file_lines(text), (std::vector<std::string>{"a", "c"}));
  const std::string long_line(600, 'x');
  const auto pieces = text_file_lines(long_line + "\n");
  ASSERT_EQ(pieces.size(), 2u);
  EXPECT_EQ(pieces[0].size(), 511u);
  EXPECT_EQ(pieces[1].size(), 89u);
  // Exactly 511 and a newline: the newline comes alone, as an empty line.
  EXPECT_EQ(text_file_lines(std::string(511, 'y') + "\n").size(), 2u);
}

}  // namespace
}  // namespace rod
