#pragma once
/// Text drawn by Radiance's text patterns (`brighttext`, `colortext`, `mixtext`; reference
/// manual, "Text"): a polygon font (`.fnt`, src/common/font.c), lines of text laid out in
/// it the three ways font.c spaces them, and the test of whether a point on the surface
/// falls inside a character (src/rt/text.c). Written by hand: no library reads Radiance's
/// font files, and the layout must be Radiance's to the glyph unit for the same words to
/// land in the same place.
#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "rod/core/expected.h"
#include "rod/math/vec.h"

namespace rod {

/// One character of a polygon font: a polygon on a 256 x 256 grid (x right, y up from the
/// line's bottom), filled even-odd; no vertices for a space.
struct Glyph {
  std::vector<std::uint8_t> xy;  ///< x0 y0 x1 y1 ...
  /// The extent font.c keeps: it starts at 128 on both axes, so it always spans 128
  /// (a '.' at x 110..140 has left 110, right 140; one at 20..60 has right 128). The
  /// squeezed spacing depends on it.
  int left = 128, right = 128, bottom = 128, top = 128;
  bool blank() const { return xy.empty(); }
  /// True when (x, y), in grid units, is inside the polygon (even-odd).
  bool covers(double x, double y) const;
};

class PolygonFont {
 public:
  /// Parses a font file's text (`file_name` for messages): for each character, its code
  /// (1..255), its vertex count (0..32000), then the vertices' x y (0..255), all integers
  /// separated by white space; `#` starts a comment to the end of the line. Errors:
  /// invalid_input, `file:line: what` (a duplicate or illegal character, a bad count or
  /// vertex, a word that is not an integer, the file ending inside a character).
  [[nodiscard]] static Expected<PolygonFont> parse(std::string_view text, std::string_view file_name);

  /// The glyph of byte `c`, nullptr when the font has none (byte 0 never has one).
  const Glyph* glyph(unsigned char c) const {
    return m_index[c] < 0 ? nullptr : &m_glyphs[std::size_t(m_index[c])];
  }
  /// The mean width of the glyphs with both a width and a height, in grid units
  /// (integer, as font.c keeps it); 0 when there are none.
  int mean_width() const { return m_mean_width; }

 private:
  std::array<std::int16_t, 256> m_index{};  ///< per byte, into m_glyphs; -1: none
  std::vector<Glyph> m_glyphs;
  int m_mean_width = 0;
};

/// Lines of text in a font, placed on a surface as a text pattern places them: from the
/// anchor, characters advance along the right vector and lines along the down vector.
class TextBlock {
 public:
  /// `lines` in `font` (each cut at kTextLineBytes), anchored at `origin` (upper left), `right` one character's step,
  /// `down` one line's. `spacing`, the pattern's optional last argument: absent, every
  /// character takes one step; 0, the same spacing but a step of the font's mean width;
  /// positive, proportional spacing of that fraction of a character between glyphs (runs
  /// of three spaces or more keep their place, as columns); negative, glyphs squeezed
  /// together with -spacing between them. Errors: invalid_input when `right` and `down`
  /// are parallel or zero or not finite, or |spacing| is over 100.
  [[nodiscard]] static Expected<TextBlock> make(std::shared_ptr<const PolygonFont> font, std::vector<std::string> lines,
                                                const Vec3d& origin, const Vec3d& right, const Vec3d& down,
                                                std::optional<double> spacing);

  /// True when point `p` (in the pattern's frame) falls inside a character's glyph.
  bool covers(const Vec3d& p) const;
  /// True when the point `across` character steps right of the anchor and `below` lines
  /// below it falls inside a character's glyph.
  bool covers(double across, double below) const;

  /// Where each character of line `line` starts, in grid units from the line's start,
  /// and after the last, the line's width: what the spacing rule gave (for tests).
  std::vector<int> starts(std::size_t line) const;

 private:
  struct Line {
    std::string text;
    /// gaps[0]: from the line's start to the first character's origin; gaps[i + 1]: from
    /// character i's origin to the next one's (font.c's spacing array).
    std::vector<int> gaps;
    int width = 0;  ///< where the line ends, in grid units
  };
  std::shared_ptr<const PolygonFont> m_font;
  std::vector<Line> m_lines;
  Vec3d m_origin;
  Vec3d m_across;  ///< dot with (p - origin): steps along `right`, 0 along `down`
  Vec3d m_below;   ///< dot with (p - origin): steps along `down`, 0 along `right`
  double m_step = 255;  ///< grid units per step along `right`
};

/// The longest line of text: Radiance reads them into a buffer of 512 bytes.
inline constexpr std::size_t kTextLineBytes = 511;

/// A text file's lines as Radiance reads them (fgets into 512 bytes): split at newlines,
/// the newline dropped, a line longer than 511 bytes split into pieces of 511, a line
/// ending at a NUL byte.
std::vector<std::string> text_file_lines(std::string_view text);

}  // namespace rod
