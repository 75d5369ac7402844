#include "rod/scene/polygon_text.h"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>

#include <fmt/format.h>

namespace rod {

namespace {

constexpr int kGrid = 255;  ///< a character cell's size in grid units (font.c's 255)

/// Reads the white-space separated integers of a font file, `#` comments skipped,
/// counting lines for messages.
class FontReader {
 public:
  FontReader(std::string_view text, std::string_view file) : m_text(text), m_file(file) {}
  /// The next integer into `value`; false at the end of the text. An error for a word
  /// that is not an integer or does not fit in an int.
  Expected<bool> next(long& value) {
    while (m_at < m_text.size()) {
      const char c = m_text[m_at];
      if (c == '#') {
        while (m_at < m_text.size() && m_text[m_at] != '\n') ++m_at;
      } else if (c == ' ' || c == '\t' || c == '\n' || c == '\r' || c == '\f' || c == '\v') {
        if (c == '\n') ++m_line;
        ++m_at;
      } else {
        break;
      }
    }
    if (m_at >= m_text.size()) return false;
    std::size_t end = m_at;
    while (end < m_text.size() && m_text[end] != '#' && !std::isspace(static_cast<unsigned char>(m_text[end]))) ++end;
    const std::string_view word = m_text.substr(m_at, end - m_at);
    m_at = end;
    const char* first = word.data();
    if (!word.empty() && word[0] == '+') ++first;  // atoi's sign
    const auto [stop, ec] = std::from_chars(first, word.data() + word.size(), value);
    if (ec != std::errc() || stop != word.data() + word.size() || first == word.data() + word.size())
      return fail(ErrorCode::invalid_input, where() + fmt::format("\"{}\" is not an integer", word));
    return true;
  }
  std::string where() const { return fmt::format("{}:{}: ", m_file, m_line); }

 private:
  std::string_view m_text, m_file;
  std::size_t m_at = 0;
  int m_line = 1;
};

/// font.c's uniftext(): every character with a glyph one cell wide, others none.
int uniform_gaps(const std::string& s, const PolygonFont& font, std::vector<int>& gaps) {
  gaps.assign(s.size() + 1, 0);
  int width = 0;
  for (std::size_t i = 0; i < s.size(); ++i)
    width += gaps[i + 1] = font.glyph(static_cast<unsigned char>(s[i])) ? kGrid : 0;
  return width;
}

/// font.c's squeeztext(): glyphs `between` grid units apart, ink to ink (half of it on
/// each side); a space is the mean width wide; characters without a glyph take no room.
int squeezed_gaps(const std::string& s, const PolygonFont& font, int between, std::vector<int>& gaps) {
  gaps.assign(s.size() + 1, 0);
  const int half = between / 2;
  // `pending`: from the last glyph's origin to where the next character's cell begins.
  int width = 0, pending = half;
  bool started = false;
  for (std::size_t i = 0; i < s.size(); ++i) {
    const Glyph* g = font.glyph(static_cast<unsigned char>(s[i]));
    if (!g) {
      // Before the first glyph a character sits at the start; after it, where the next
      // cell would begin, and the next one begins there too.
      if (!started) continue;
      gaps[i] = pending;
      width += pending;
      pending = 0;
      continue;
    }
    started = true;
    if (g->blank()) {
      gaps[i] = pending;
      width += pending;
      pending = font.mean_width();
    } else {
      gaps[i] = pending + half - g->left;
      width += gaps[i];
      pending = g->right + half;
    }
  }
  gaps[s.size()] = pending + half;
  width += gaps[s.size()];
  return width;
}

/// font.c's proptext(): squeezed, then each run of characters up to `columns` or more
/// spaces in a row is stretched or shrunk to the mean width plus `between` per character,
/// the difference shared out over its characters: words keep their squeezed shapes and
/// columns line up.
int proportional_gaps(const std::string& s, const PolygonFont& font, int between, std::size_t columns,
                      std::vector<int>& gaps) {
  squeezed_gaps(s, font, between, gaps);
  int width = gaps[0];
  std::size_t at = 0;  // the run's first character; its advance is gaps[at + 1]
  while (at < s.size()) {
    std::size_t end = at;
    int have = 0, count = 0;  // the run's advances as squeezed; its characters with glyphs
    while (end < s.size()) {
      std::size_t next = end + 1;
      have += gaps[end + 1];
      if (font.glyph(static_cast<unsigned char>(s[end]))) {
        // A glyph takes the spaces after it into its run.
        for (const Glyph* g; next < s.size() && (g = font.glyph(static_cast<unsigned char>(s[next]))) && g->blank();
             ++next)
          have += gaps[next + 1];
        count += int(next - end);
      }
      const bool column = columns > 0 && next - end > columns;
      end = next;
      if (column) break;
    }
    const int target = count * (font.mean_width() + between);
    width += target;
    int change = target - have;
    for (std::size_t k = at; k < end; ++k) {
      const int share = change / int(end - k);  // truncated, as C divides
      gaps[k + 1] += share;
      change -= share;
    }
    at = end;
  }
  return width;
}

}  // namespace

bool Glyph::covers(double x, double y) const {
  // The extent first, as text.c: [left, right) x [bottom, top).
  if (xy.empty() || !(x >= left && x < right && y >= bottom && y < top)) return false;
  // Even-odd: count the edges crossed by a ray from (x, y) towards +x.
  const std::size_t n = xy.size() / 2;
  bool inside = false;
  for (std::size_t i = 0, j = n - 1; i < n; j = i++) {
    const double xi = xy[2 * i], yi = xy[2 * i + 1], xj = xy[2 * j], yj = xy[2 * j + 1];
    if ((yi > y) == (yj > y)) continue;
    const double crossing = xj + (y - yj) * (xi - xj) / (yi - yj);
    if (x < crossing) inside = !inside;
  }
  return inside;
}

Expected<PolygonFont> PolygonFont::parse(std::string_view text, std::string_view file_name) {
  PolygonFont font;
  font.m_index.fill(-1);
  FontReader in(text, file_name);
  long wsum = 0, counted = 0;
  for (;;) {
    long code = 0;
    auto more = in.next(code);
    if (!more) return unexpected(more.error());
    if (!*more) break;
    const std::string at = in.where();
    if (code < 1 || code > 255)
      return fail(ErrorCode::invalid_input, at + fmt::format("illegal character {} (expected 1..255)", code));
    if (font.m_index[std::size_t(code)] >= 0)
      return fail(ErrorCode::invalid_input, at + fmt::format("duplicate character {}", code));
    long count = 0;
    auto got = in.next(count);
    if (!got) return unexpected(got.error());
    if (!*got || count < 0 || count > 32000)
      return fail(ErrorCode::invalid_input,
                  in.where() + fmt::format("character {}: bad number of vertices (expected 0..32000)", code));
    Glyph g;
    g.xy.reserve(std::size_t(2 * count));
    for (long k = 0; k < 2 * count; ++k) {
      long v = 0;
      auto read = in.next(v);
      if (!read) return unexpected(read.error());
      if (!*read || v < 0 || v > 255)
        return fail(ErrorCode::invalid_input,
                    in.where() + fmt::format("character {}: bad vertex {} of {} (expected integers 0..255)", code,
                                             k / 2 + 1, count));
      g.xy.push_back(std::uint8_t(v));
      // font.c widens the extent from 128 with an if/else-if: one side per value.
      int& low = k % 2 == 0 ? g.left : g.bottom;
      int& high = k % 2 == 0 ? g.right : g.top;
      if (v < low) low = int(v);
      else if (v > high) high = int(v);
    }
    if (g.right > g.left && g.top > g.bottom) {
      wsum += g.right - g.left;
      ++counted;
    }
    font.m_index[std::size_t(code)] = std::int16_t(font.m_glyphs.size());
    font.m_glyphs.push_back(std::move(g));
  }
  font.m_mean_width = counted ? int(wsum / counted) : 0;
  return font;
}

Expected<TextBlock> TextBlock::make(std::shared_ptr<const PolygonFont> font, std::vector<std::string> lines,
                                    const Vec3d& origin, const Vec3d& right, const Vec3d& down,
                                    std::optional<double> spacing) {
  // The dual basis of (right, down) in their plane: m_across . right = 1, m_across . down
  // = 0 and the reverse, so that a point's coordinates count steps even when the two are
  // not at right angles (text.c's construction).
  const Vec3d normal = cross(down, right);
  const double area2 = length_squared(normal);
  const double rr = length_squared(right), dd = length_squared(down);
  if (!std::isfinite(area2) || !std::isfinite(rr) || !std::isfinite(dd) || area2 <= 1e-12 * rr * dd || area2 == 0)
    return fail(ErrorCode::invalid_input, "the right and down vectors are parallel or zero");
  if (spacing && !(std::fabs(*spacing) <= 100))
    return fail(ErrorCode::invalid_input, fmt::format("spacing {} out of range (|spacing| <= 100)", *spacing));
  TextBlock t;
  t.m_origin = origin;
  t.m_across = cross(normal, down) / area2;
  t.m_below = cross(right, normal) / area2;
  t.m_font = std::move(font);
  const int between = spacing ? int(*spacing * kGrid) : 0;  // truncated, as text.c's int
  t.m_step = spacing ? t.m_font->mean_width() + kGrid * std::fabs(*spacing) : kGrid;
  t.m_lines.reserve(lines.size());
  for (std::string& s : lines) {
    Line line;
    line.text = std::move(s);
    // As Radiance's buffer: so that a line's width in grid units stays well inside an int.
    if (line.text.size() > kTextLineBytes) line.text.resize(kTextLineBytes);
    line.width = between < 0   ? squeezed_gaps(line.text, *t.m_font, -between, line.gaps)
                 : between > 0 ? proportional_gaps(line.text, *t.m_font, between, 3, line.gaps)
                               : uniform_gaps(line.text, *t.m_font, line.gaps);
    t.m_lines.push_back(std::move(line));
  }
  return t;
}

bool TextBlock::covers(const Vec3d& p) const {
  const Vec3d v = p - m_origin;
  return covers(dot(v, m_across), dot(v, m_below));
}

bool TextBlock::covers(double across, double below) const {
  const double x = across * m_step;
  if (!(x >= 0) || !(below >= 0) || below >= double(m_lines.size())) return false;
  const std::size_t row = std::size_t(below);
  const Line& line = m_lines[row];
  if (x >= line.width) return false;
  const int cell = int(x);
  const double fraction = x - cell;
  const double y = (double(row + 1) - below) * kGrid;  // up from the line's bottom
  // Every character whose cell holds the point: cells overlap when glyphs are squeezed.
  // The origins rise but for a shrunken proportional run; as text.c, stop at the first
  // origin past the point.
  int rest = cell;
  for (std::size_t i = 0; i < line.gaps.size(); ++i) {
    rest -= line.gaps[i];
    if (rest < 0) break;
    if (rest < kGrid && i < line.text.size())
      if (const Glyph* g = m_font->glyph(static_cast<unsigned char>(line.text[i])); g && g->covers(rest + fraction, y))
        return true;
  }
  return false;
}

std::vector<int> TextBlock::starts(std::size_t line) const {
  std::vector<int> out;
  int at = 0;
  for (std::size_t i = 0; i < m_lines[line].gaps.size(); ++i) out.push_back(at += m_lines[line].gaps[i]);
  out.back() = m_lines[line].width;
  return out;
}

std::vector<std::string> text_file_lines(std::string_view text) {
  // As fgets() into 512 bytes: at most 511 at a time, up to and with a newline, which is
  // then dropped; a line stops at a NUL byte (strlen).
  constexpr std::size_t kPiece = kTextLineBytes;
  std::vector<std::string> lines;
  std::size_t at = 0;
  while (at < text.size()) {
    std::size_t n = std::min(kPiece, text.size() - at);
    if (const std::size_t newline = text.substr(at, n).find('\n'); newline != std::string_view::npos) n = newline + 1;
    std::string_view piece = text.substr(at, n);
    at += n;
    if (piece.back() == '\n') piece.remove_suffix(1);
    lines.emplace_back(piece.substr(0, piece.find('\0')));
  }
  return lines;
}

}  // namespace rod
