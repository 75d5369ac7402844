#include "rod/scene/klems_bsdf.h"

#include <algorithm>
#include <cctype>
#include <deque>
#include <charconv>
#include <climits>
#include <cmath>
#include <memory>
#include <mutex>
#include <optional>

#include <fmt/format.h>
#include <libxml/parser.h>
#include <libxml/tree.h>

namespace rod {

namespace {

/// Patches of one basis at most: a matrix holds the square of it, four times.
constexpr int kMaxPatches = 1024;

/// bsdf_m.c's abase_list: the three bases that a file may name without defining.
struct NamedBasis {
  const char* name;
  std::vector<double> bounds;
  std::vector<int> phis;
};
const std::vector<NamedBasis>& standard_bases() {
  static const std::vector<NamedBasis> bases = {
      {"LBNL/Klems Full", {0, 5, 15, 25, 35, 45, 55, 65, 75, 90}, {1, 8, 16, 20, 24, 24, 24, 16, 12}},
      {"LBNL/Klems Half", {0, 6.5, 19.5, 32.5, 45.5, 58.5, 71.5, 90}, {1, 8, 12, 16, 20, 12, 8}},
      {"LBNL/Klems Quarter", {0, 9, 27, 45, 63, 90}, {1, 8, 12, 12, 8}},
  };
  return bases;
}

/// CIE XYZ to Radiance's RGB (color.h's standard primaries, equal-energy white), made from
/// the chromaticities rather than copied digits: x, y of R, G, B and white.
std::array<std::array<double, 3>, 3> xyz_to_rgb() {
  const double xy[4][2] = {{0.640, 0.330}, {0.290, 0.600}, {0.150, 0.060}, {1.0 / 3, 1.0 / 3}};
  double c[3][3];  // columns: each primary's XYZ at Y = 1
  for (int k = 0; k < 3; ++k) {
    c[0][k] = xy[k][0] / xy[k][1];
    c[1][k] = 1;
    c[2][k] = (1 - xy[k][0] - xy[k][1]) / xy[k][1];
  }
  const auto det3 = [](const double m[3][3]) {
    return m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
           m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
  };
  // Scale the primaries so that they sum to the white (X, Y, Z at Y = 1), by Cramer's rule.
  const double w[3] = {xy[3][0] / xy[3][1], 1, (1 - xy[3][0] - xy[3][1]) / xy[3][1]};
  const double d = det3(c);
  double m[3][3];
  for (int k = 0; k < 3; ++k) {
    double t[3][3];
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) t[i][j] = j == k ? w[i] : c[i][j];
    const double s = det3(t) / d;
    for (int i = 0; i < 3; ++i) m[i][k] = c[i][k] * s;
  }
  // Invert the RGB-to-XYZ matrix m.
  const double dm = det3(m);
  std::array<std::array<double, 3>, 3> inv{};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      const int a = (j + 1) % 3, b = (j + 2) % 3, p = (i + 1) % 3, q = (i + 2) % 3;
      inv[i][j] = (m[a][p] * m[b][q] - m[a][q] * m[b][p]) / dm;
    }
  return inv;
}

struct XmlDocFree {
  void operator()(xmlDoc* d) const { xmlFreeDoc(d); }
};
struct XmlFree {
  void operator()(xmlChar* s) const { xmlFree(s); }
};

bool named(const xmlNode* n, const char* name) {
  return n != nullptr && n->type == XML_ELEMENT_NODE && xmlStrcmp(n->name, BAD_CAST name) == 0;
}

const xmlNode* child(const xmlNode* parent, const char* name) {
  if (parent == nullptr) return nullptr;
  for (const xmlNode* c = parent->children; c != nullptr; c = c->next)
    if (named(c, name)) return c;
  return nullptr;
}

std::vector<const xmlNode*> children(const xmlNode* parent, const char* name) {
  std::vector<const xmlNode*> out;
  if (parent == nullptr) return out;
  for (const xmlNode* c = parent->children; c != nullptr; c = c->next)
    if (named(c, name)) out.push_back(c);
  return out;
}

/// The element's text, spaces at both ends cut (ezxml_txt() as bsdf_m.c compares it).
std::string text(const xmlNode* n) {
  if (n == nullptr) return {};
  std::unique_ptr<xmlChar, XmlFree> c(xmlNodeGetContent(n));
  if (!c) return {};
  std::string s(reinterpret_cast<const char*>(c.get()));
  const auto first = s.find_first_not_of(" \t\r\n");
  if (first == std::string::npos) return {};
  return s.substr(first, s.find_last_not_of(" \t\r\n") - first + 1);
}

bool same(const std::string& a, const char* b) {  // strcasecmp()
  const std::size_t n = std::char_traits<char>::length(b);
  if (a.size() != n) return false;
  for (std::size_t i = 0; i < n; ++i)
    if (std::tolower(static_cast<unsigned char>(a[i])) != std::tolower(static_cast<unsigned char>(b[i])))
      return false;
  return true;
}

}  // namespace

Expected<KlemsBasis> KlemsBasis::make(const std::vector<double>& bounds, const std::vector<int>& phis) {
  if (phis.empty() || bounds.size() != phis.size() + 1)
    return fail(ErrorCode::invalid_input, "an angle basis without rings");
  KlemsBasis b;
  for (std::size_t k = 0; k < phis.size(); ++k) {
    if (!(bounds[k + 1] > bounds[k]) || bounds[0] != 0 || !(bounds[k + 1] <= 90))
      return fail(ErrorCode::invalid_input,
                  fmt::format("ring {}: polar bounds {:g} to {:g} (they must rise from 0 to at most 90)", k + 1,
                              bounds[k], bounds[k + 1]));
    if (phis[k] <= 0 || (phis[k] == 1 && k > 0) || phis[k] > kMaxPatches)
      return fail(ErrorCode::invalid_input, fmt::format("ring {}: illegal phi count {}", k + 1, phis[k]));
    if (b.m_size + phis[k] > kMaxPatches)
      return fail(ErrorCode::limit_exceeded, fmt::format("an angle basis of over {} patches", kMaxPatches));
    b.m_first.push_back(b.m_size);
    b.m_size += phis[k];
    b.m_phis.push_back(phis[k]);
    for (int j = 0; j < phis[k]; ++j) b.m_ring_of.push_back(int(k));
  }
  for (const double t : bounds) {
    const double c = std::cos(t * kPiD / 180);
    b.m_cos2.push_back(float(c * c));
  }
  for (std::size_t k = 0; k < phis.size(); ++k)
    b.m_psa.push_back(float(kPiD * (double(b.m_cos2[k]) - double(b.m_cos2[k + 1])) / phis[k]));
  b.m_bounds = bounds;
  return b;
}

int KlemsBasis::patch(const Vec3f& d) const {
  // fo_getndx(): the ring by polar angle in degrees, the patch by azimuth rounded.
  if (!(d.z >= 0) || !(d.z <= 1.00001f)) return -1;
  const double pol = std::acos(std::min(1.0, double(d.z))) * 180 / kPiD;
  std::size_t ring = 0;
  while (ring + 1 < m_bounds.size() && m_bounds[ring + 1] <= pol) ++ring;
  if (ring + 1 >= m_bounds.size()) return -1;  // past the last ring
  double azi = std::atan2(double(d.y), double(d.x)) * 180 / kPiD;
  if (azi < 0) azi += 360;
  int k = int(azi / 360 * m_phis[ring] + 0.5);
  if (k >= m_phis[ring] || k < 0) k = 0;
  return m_first[ring] + k;
}

Vec3f KlemsBasis::sample(int patch, float u1, float u2) const {
  // fo_getvec(): cos^2 uniform between the ring's bounds, the azimuth about the centre.
  const int ring = m_ring_of[std::size_t(patch)];
  const int k = patch - m_first[std::size_t(ring)];
  const float c2 = (1 - u1) * m_cos2[std::size_t(ring)] + u1 * m_cos2[std::size_t(ring) + 1];
  const float z = std::sqrt(std::max(c2, 0.0f)), s = std::sqrt(std::max(0.0f, 1 - c2));
  const float azi = 2 * kPi * (float(k) + u2 - 0.5f) / float(m_phis[std::size_t(ring)]);
  return {std::cos(azi) * s, std::sin(azi) * s, z};
}

int KlemsBsdf::in_patch(KlemsPart p, const Vec3f& in) const {
  // In on the front (rf, tf): fi_getndx(), the azimuth turned half round; on the back:
  // bi_getndx(), the direction reversed.
  if (p == KlemsPart::rf || p == KlemsPart::tf) return m_basis.patch({-in.x, -in.y, in.z});
  return m_basis.patch(-in);
}

int KlemsBsdf::out_patch(KlemsPart p, const Vec3f& out) const {
  // Out on the front (rf, tb): fo_getndx(); on the back: bo_getndx(), z mirrored.
  if (p == KlemsPart::rf || p == KlemsPart::tb) return m_basis.patch(out);
  return m_basis.patch({out.x, out.y, -out.z});
}

void KlemsBsdf::finish(Part& part) {
  if (part.value.empty()) return;
  const std::size_t n = std::size_t(m_basis.size());
  // extract_diffuse(): the smallest value (per channel) is a Lambertian part, if its
  // brightness is over .01 / pi.
  Rgb low(1e30f);
  for (const Rgb& v : part.value) low = Rgb(std::min(low.r, v.r), std::min(low.g, v.g), std::min(low.b, v.b));
  if (brightness(low) > 0.01f / kPi) {
    for (Rgb& v : part.value) v = v - low;
    part.lambertian = low * kPi;
  }
  part.cdf.assign(n * (n + 1), 0.0f);
  part.albedo.assign(n, Rgb{});
  for (std::size_t i = 0; i < n; ++i) {
    float sum = 0;
    Rgb albedo;
    for (std::size_t o = 0; o < n; ++o) {
      const Rgb& v = part.value[o * n + i];
      const float psa = m_basis.projected_solid_angle(int(o));
      albedo += v * psa;
      sum += std::max(0.0f, brightness(v)) * psa;
      part.cdf[i * (n + 1) + o + 1] = sum;
    }
    part.albedo[i] = albedo;
  }
}

Rgb KlemsBsdf::value(KlemsPart p, const Vec3f& in, const Vec3f& out) const {
  const Part& part = m_parts[index(p)];
  if (part.value.empty()) return {};
  const int i = in_patch(p, in), o = out_patch(p, out);
  if (i < 0 || o < 0) return {};
  return part.value[std::size_t(o) * std::size_t(m_basis.size()) + std::size_t(i)];
}

Rgb KlemsBsdf::smoothed_value(KlemsPart p, const Vec3f& in, const Vec3f& out) const {
  const Part& part = m_parts[index(p)];
  if (part.value.empty()) return {};
  const int i = in_patch(p, in), o = out_patch(p, out);
  if (i < 0 || o < 0) return {};
  // SDsizeBSDF(SDqueryMin): the smaller projected solid angle; bsdf_jitter() moves x and
  // y of the view vector by up to half its square root either way.
  const float side = std::sqrt(std::min(m_basis.projected_solid_angle(i), m_basis.projected_solid_angle(o)));
  // The mean over that square, by the midpoints of a 4 x 4 grid: a 2 x 2 one left the
  // lobed test file's direct light up to 15 % off rtrace's at single points.
  // Only `in` moves: the outgoing patch's row is looked up once.
  constexpr int kGrid = 4;
  const Rgb* row = part.value.data() + std::size_t(o) * std::size_t(m_basis.size());
  Rgb sum;
  for (int a = 0; a < kGrid; ++a)
    for (int b = 0; b < kGrid; ++b) {
      const float dx = (float(a) + 0.5f) / kGrid - 0.5f, dy = (float(b) + 0.5f) / kGrid - 0.5f;
      const int moved = in_patch(p, normalize(Vec3f{in.x + dx * side, in.y + dy * side, in.z}));
      if (moved >= 0) sum += row[moved];
    }
  return sum * (1.0f / (kGrid * kGrid));
}

float KlemsBsdf::max_scattering(KlemsPart p) const {
  const Part& part = m_parts[index(p)];
  float most = 0;
  for (const Rgb& a : part.albedo) most = std::max(most, brightness(a));
  return brightness(part.lambertian) + most;
}

Rgb KlemsBsdf::albedo(KlemsPart p, const Vec3f& in) const {
  const Part& part = m_parts[index(p)];
  if (part.value.empty()) return {};
  const int i = in_patch(p, in);
  return i < 0 ? Rgb{} : part.albedo[std::size_t(i)];
}

float KlemsBsdf::pdf(KlemsPart p, const Vec3f& in, const Vec3f& out) const {
  const Part& part = m_parts[index(p)];
  if (part.value.empty()) return 0;
  const int i = in_patch(p, in), o = out_patch(p, out);
  if (i < 0 || o < 0) return 0;
  const std::size_t n = std::size_t(m_basis.size());
  const float total = part.cdf[std::size_t(i) * (n + 1) + n];
  if (!(total > 0)) return 0;
  return std::max(0.0f, brightness(part.value[std::size_t(o) * n + std::size_t(i)])) * std::fabs(out.z) / total;
}

bool KlemsBsdf::sample(KlemsPart p, const Vec3f& in, float u0, float u1, float u2, Vec3f& out, float& pdf) const {
  const Part& part = m_parts[index(p)];
  if (part.value.empty()) return false;
  const int i = in_patch(p, in);
  if (i < 0) return false;
  const std::size_t n = std::size_t(m_basis.size());
  const float* row = part.cdf.data() + std::size_t(i) * (n + 1);
  const float total = row[n];
  if (!(total > 0)) return false;
  // The first patch whose running sum passes u0 of the total.
  const std::size_t o = std::min(std::size_t(std::upper_bound(row + 1, row + n + 1, u0 * total) - (row + 1)), n - 1);
  const Vec3f v = m_basis.sample(int(o), u1, u2);
  out = (p == KlemsPart::rf || p == KlemsPart::tb) ? v : Vec3f{v.x, v.y, -v.z};  // fo_getvec(), bo_getvec()
  pdf = std::max(0.0f, brightness(part.value[o * n + std::size_t(i)])) * std::fabs(out.z) / total;
  return pdf > 0;
}

KlemsThrough KlemsBsdf::through(KlemsPart p, const Vec3f& in) const {
  KlemsThrough t;
  const Part& part = m_parts[index(p)];
  if (part.value.empty()) return t;
  const int i = in_patch(p, in);
  if (i < 0) return t;
  // m_bsdf.c's dir2check: the straight line and rings of offsets around it, in units of
  // the smallest patch's side.
  static constexpr float kOffsets[29][2] = {
      {0, 0},       {-0.6f, 0},    {0, 0.6f},    {0, -0.6f},   {0.6f, 0},    {-0.6f, 0.6f}, {-0.6f, -0.6f},
      {0.6f, 0.6f}, {0.6f, -0.6f}, {-1.2f, 0},   {0, 1.2f},    {0, -1.2f},   {1.2f, 0},     {-1.2f, 1.2f},
      {-1.2f, -1.2f}, {1.2f, 1.2f}, {1.2f, -1.2f}, {-1.8f, 0}, {0, 1.8f},    {0, -1.8f},    {1.8f, 0},
      {-1.8f, 1.8f}, {-1.8f, -1.8f}, {1.8f, 1.8f}, {1.8f, -1.8f}, {-2.4f, 0}, {0, 2.4f},   {0, -2.4f},
      {2.4f, 0}};
  const float min_psa = m_basis.smallest_projected_solid_angle();
  const float radius = std::sqrt(min_psa);
  const Rgb diffuse = part.lambertian / kPi;
  struct Sample {
    float y;  // brightness with the Lambertian part, as SDevalBSDF() gives it
    Rgb rest;
    float psa;
    int out;  // its outgoing patch
  };
  std::array<Sample, 29> s{};
  for (std::size_t k = 0; k < 29; ++k) {
    const Vec3f d = normalize(Vec3f{-in.x + kOffsets[k][0] * radius, -in.y + kOffsets[k][1] * radius, -in.z});
    const int o = out_patch(p, d);
    s[k].out = o;
    s[k].rest = o < 0 ? Rgb{} : part.value[std::size_t(o) * std::size_t(m_basis.size()) + std::size_t(i)];
    s[k].y = brightness(s[k].rest + diffuse);
    // SDsizeBSDF(SDqueryMin): the smaller of the two patches'.
    s[k].psa = o < 0 ? kPi : std::min(m_basis.projected_solid_angle(i), m_basis.projected_solid_angle(o));
  }
  // Brightest first; ties by patch, so that a patch's samples lie together (the test
  // for the same patch below looks at the one before).
  std::stable_sort(s.begin(), s.end(),
                   [](const Sample& a, const Sample& b) { return a.y > b.y || (a.y == b.y && a.out < b.out); });
  if (!(s[0].y > 1e-6f)) return t;
  Rgb peak, surround;
  float peak_psa = 0, surround_psa = 0, peak_y = 0;
  int n = 0;
  for (std::size_t k = 0; k < 29; ++k) {
    // The same patch again. m_bsdf.c compares the values, which bsdf_m.c's mBSDF_color()
    // makes differ from patch to patch by a tiny perturbation; here the patches.
    if (k > 0 && s[k].out == s[k - 1].out) continue;
    if (s[k].psa > 1.5f * min_psa || peak_y > 8 * s[k].y * float(n)) {
      if (k == 0) return t;  // the brightest is no peak
      surround += s[k].rest * s[k].psa;
      surround_psa += s[k].psa;
      continue;
    }
    peak += s[k].rest * s[k].psa;
    peak_psa += s[k].psa;
    peak_y += s[k].y;
    ++n;
    if (s[k].out >= 0 && !t.in_peak(s[k].out)) t.patches[std::size_t(t.count++)] = std::int16_t(s[k].out);
  }
  if (surround_psa < 0.2f * peak_psa || brightness(peak) < 0.0005f) return KlemsThrough{};
  t.peak = peak;
  t.surround = surround / surround_psa;
  t.reach_psa = min_psa;
  return t;
}

/// Reads the XML into a KlemsBsdf (bsdf.c's SDloadFile() and bsdf_m.c's SDloadMtx()).
class KlemsReader {
 public:
  KlemsReader(const std::string& shown) : m_shown(shown) {}

  tl::unexpected<Error> bad(const xmlNode* at, const std::string& what,
                            ErrorCode code = ErrorCode::invalid_input) const {
    return fail(code, fmt::format("{}:{}: {}", m_shown, at != nullptr ? xmlGetLineNo(at) : 1, what));
  }

  Expected<std::shared_ptr<const KlemsBsdf>> read(std::string_view bytes) {
    static std::once_flag init;
    std::call_once(init, [] { xmlInitParser(); });
    if (bytes.size() > std::size_t(INT_MAX)) return fail(ErrorCode::limit_exceeded, m_shown + ": BSDF file too large");
    std::unique_ptr<xmlDoc, XmlDocFree> doc(xmlReadMemory(bytes.data(), int(bytes.size()), nullptr, nullptr,
                                                          XML_PARSE_NONET | XML_PARSE_NOERROR | XML_PARSE_NOWARNING |
                                                              XML_PARSE_BIG_LINES));
    if (!doc) {
      const xmlError* e = xmlGetLastError();
      std::string message = e != nullptr && e->message != nullptr ? e->message : "not XML";
      while (!message.empty() && (message.back() == '\n' || message.back() == ' ')) message.pop_back();
      return fail(ErrorCode::invalid_input,
                  fmt::format("{}:{}: not well-formed XML: {}", m_shown, e != nullptr && e->line > 0 ? e->line : 1,
                              message));
    }
    const xmlNode* root = xmlDocGetRootElement(doc.get());
    if (!named(root, "WindowElement")) return bad(root, "not a BSDF file (no WindowElement)");
    const xmlNode* layer = child(child(root, "Optical"), "Layer");
    if (layer == nullptr) return bad(root, "no Optical Layer");
    const xmlNode* definition = child(layer, "DataDefinition");
    const xmlNode* structure = child(definition, "IncidentDataStructure");
    const std::string kind = text(structure);
    bool rows = false;
    if (same(kind, "Rows")) {
      rows = true;
    } else if (!same(kind, "Columns")) {
      if (kind.rfind("TensorTree", 0) == 0)
        return bad(structure, "tensor-tree BSDF data (" + kind + ") are not read yet; RoD reads Klems matrices",
                   ErrorCode::unsupported);
      return bad(structure != nullptr ? structure : layer,
                 kind.empty() ? "missing IncidentDataStructure" : "unsupported IncidentDataStructure \"" + kind + "\"");
    }
    for (const xmlNode* ab : children(definition, "AngleBasis"))
      if (auto ok = angle_basis(ab); !ok) return unexpected(ok.error());

    auto bsdf = std::make_shared<KlemsBsdf>();
    // Per part, the Y (Visible), X and Z matrices as the file gives them.
    std::array<std::array<std::vector<float>, 3>, 4> channels;
    const KlemsBasis* basis = nullptr;
    std::string basis_name;
    for (const xmlNode* wd : children(layer, "WavelengthData")) {
      const std::string wavelength = text(child(wd, "Wavelength"));
      int channel = -1;
      if (same(wavelength, "Visible")) channel = 1;
      else if (same(wavelength, "CIE-X")) channel = 0;
      else if (same(wavelength, "CIE-Z")) channel = 2;
      else continue;  // Solar, NIR: not light
      for (const xmlNode* block : children(wd, "WavelengthDataBlock")) {
        const xmlNode* dir = child(block, "WavelengthDataDirection");
        const std::string direction = text(dir);
        KlemsPart part;
        // Radiance's front and back are WINDOW's reversed (bsdf_m.c's load_bsdf_data()).
        if (same(direction, "Transmission Front")) part = KlemsPart::tb;
        else if (same(direction, "Transmission Back")) part = KlemsPart::tf;
        else if (same(direction, "Reflection Front")) part = KlemsPart::rb;
        else if (same(direction, "Reflection Back")) part = KlemsPart::rf;
        else return bad(dir != nullptr ? dir : block, "unknown WavelengthDataDirection \"" + direction + "\"");
        const xmlNode* column = child(block, "ColumnAngleBasis");
        const xmlNode* row = child(block, "RowAngleBasis");
        const std::string cname = text(column), rname = text(row);
        if (cname.empty()) return bad(block, "missing ColumnAngleBasis");
        if (rname.empty()) return bad(block, "missing RowAngleBasis");
        const KlemsBasis* cb = find_basis(cname);
        if (cb == nullptr) return bad(column, "undefined ColumnAngleBasis \"" + cname + "\"");
        if (find_basis(rname) == nullptr) return bad(row, "undefined RowAngleBasis \"" + rname + "\"");
        if (!same(cname, rname.c_str()))
          return bad(row, "row basis \"" + rname + "\" differs from column basis \"" + cname +
                              "\" (RoD reads one basis for both)", ErrorCode::unsupported);
        if (basis != nullptr && !same(basis_name, cname.c_str()))
          return bad(column, "basis \"" + cname + "\" differs from the file's first, \"" + basis_name + "\"",
                     ErrorCode::unsupported);
        basis = cb;
        basis_name = cname;
        auto values = scattering_data(block, std::size_t(cb->size()), rows);
        if (!values) return unexpected(values.error());
        channels[std::size_t(part)][std::size_t(channel)] = std::move(*values);
      }
    }
    const bool visible = std::any_of(channels.begin(), channels.end(), [](const auto& c) { return !c[1].empty(); });
    if (basis == nullptr || !visible) return bad(layer, "no Visible (CIE-Y) scattering data");
    bsdf->m_basis = *basis;
    const auto to_rgb = xyz_to_rgb();
    const std::size_t n = std::size_t(basis->size());
    for (std::size_t p = 0; p < 4; ++p) {
      const auto& c = channels[p];
      if (c[1].empty()) continue;  // X and Z without Y: bsdf_m.c has no matrix to colour
      const bool colour = !c[0].empty() && !c[2].empty();
      auto& value = bsdf->m_parts[p].value;
      value.resize(n * n);
      for (std::size_t k = 0; k < n * n; ++k) {
        const double y = c[1][k];
        if (!colour) {
          value[k] = Rgb(float(y));
          continue;
        }
        const double xyz[3] = {c[0][k], y, c[2][k]};
        Rgb rgb;
        for (int i = 0; i < 3; ++i)
          rgb[i] = float(std::max(0.0, to_rgb[std::size_t(i)][0] * xyz[0] + to_rgb[std::size_t(i)][1] * xyz[1] +
                                           to_rgb[std::size_t(i)][2] * xyz[2]));
        value[k] = rgb;
      }
    }
    // One transmission given: the other by reciprocity, as bsdf.c's lookups fall back on
    // it (the light's and the viewer's roles exchanged).
    reciprocal(*bsdf, KlemsPart::tb, KlemsPart::tf);
    reciprocal(*bsdf, KlemsPart::tf, KlemsPart::tb);
    for (auto& part : bsdf->m_parts) bsdf->finish(part);
    return std::shared_ptr<const KlemsBsdf>(std::move(bsdf));
  }

 private:
  Expected<void> angle_basis(const xmlNode* ab) {
    const std::string name = text(child(ab, "AngleBasisName"));
    if (name.empty()) return bad(ab, "AngleBasis without AngleBasisName");
    if (find_basis(name) != nullptr) return {};  // load_angle_basis(): the same as the one known
    std::vector<double> bounds{0};
    std::vector<int> phis;
    for (const xmlNode* block : children(ab, "AngleBasisBlock")) {
      const xmlNode* tb = child(block, "ThetaBounds");
      auto lower = number(child(tb, "LowerTheta"), block, "LowerTheta");
      auto upper = number(child(tb, "UpperTheta"), block, "UpperTheta");
      auto count = number(child(block, "nPhis"), block, "nPhis");
      if (!lower) return unexpected(lower.error());
      if (!upper) return unexpected(upper.error());
      if (!count) return unexpected(count.error());
      if (std::fabs(*lower - bounds.back()) > 1e-4 * std::max(1.0, std::fabs(*lower)))
        return bad(block, fmt::format("LowerTheta {:g} is not the previous ring's UpperTheta {:g}", *lower,
                                      bounds.back()));
      if (!(*count >= 1 && *count <= kMaxPatches) || *count != std::floor(*count))
        return bad(block, fmt::format("illegal nPhis {:g}", *count));
      bounds.push_back(*upper);
      phis.push_back(int(*count));
    }
    auto basis = KlemsBasis::make(bounds, phis);
    if (!basis) return bad(ab, "angle basis \"" + name + "\": " + basis.error().message, basis.error().code);
    m_bases.emplace_back(name, std::move(*basis));
    return {};
  }

  Expected<double> number(const xmlNode* n, const xmlNode* parent, const char* what) const {
    const std::string t = text(n);
    double v = 0;
    const auto r = std::from_chars(t.data(), t.data() + t.size(), v);
    if (n == nullptr || t.empty() || r.ec != std::errc() || r.ptr != t.data() + t.size() || !std::isfinite(v))
      return bad(n != nullptr ? n : parent, fmt::format("{} \"{}\" is not a number", what, t));
    return v;
  }

  const KlemsBasis* find_basis(const std::string& name) {
    for (const auto& [known, basis] : m_bases)
      if (same(known, name.c_str())) return &basis;
    for (const NamedBasis& s : standard_bases())
      if (same(name, s.name)) {
        auto made = KlemsBasis::make(s.bounds, s.phis);
        m_bases.emplace_back(s.name, std::move(*made));
        return &m_bases.back().second;
      }
    return nullptr;
  }

  /// n x n numbers, separated by spaces and optionally commas; negative ones are 0
  /// (load_bsdf_data()). Stored [out * n + in] ("Columns": the file's rows are outgoing
  /// directions; "Rows": transposed).
  Expected<std::vector<float>> scattering_data(const xmlNode* block, std::size_t n, bool rows) const {
    const xmlNode* data = child(block, "ScatteringData");
    if (text(data).empty()) return bad(data != nullptr ? data : block, "missing ScatteringData");
    std::unique_ptr<xmlChar, XmlFree> content(xmlNodeGetContent(data));  // as written: its newlines give lines
    const std::string t(reinterpret_cast<const char*>(content.get()));
    std::vector<float> out(n * n);
    const char* p = t.data();
    const char* end = t.data() + t.size();
    const auto line_at = [&](const char* at) {
      return xmlGetLineNo(data) + std::count(t.data(), at, '\n');
    };
    for (std::size_t k = 0; k < n * n; ++k) {
      while (p < end && (std::isspace(static_cast<unsigned char>(*p)) || *p == ',')) ++p;
      if (p >= end)
        return fail(ErrorCode::invalid_input,
                    fmt::format("{}:{}: ScatteringData has {} values, expected {} ({} x {})", m_shown, line_at(p), k,
                                n * n, n, n));
      double v = 0;
      const char* start = *p == '+' ? p + 1 : p;
      const auto r = std::from_chars(start, end, v);
      if (r.ec != std::errc() || !std::isfinite(v))
        return fail(ErrorCode::invalid_input,
                    fmt::format("{}:{}: ScatteringData value {} (\"{}\") is not a number", m_shown, line_at(p), k + 1,
                                std::string(p, std::min<std::size_t>(std::size_t(end - p), 16))));
      // Over 1e9 per steradian a basis's sums could pass a float's range.
      if (std::fabs(v) > 1e9)
        return fail(ErrorCode::invalid_input, fmt::format("{}:{}: ScatteringData value {} ({:g}) is out of range "
                                                          "(at most 1e9 per steradian)",
                                                          m_shown, line_at(p), k + 1, v));
      p = r.ptr;
      const std::size_t at = rows ? (k % n) * n + k / n : k;
      out[at] = float(std::max(0.0, v));
    }
    return out;
  }

  /// Fills part `to` from `from` if only `from` was given: to(in, out) = from(out, in),
  /// looked up at the middle of each patch.
  static void reciprocal(KlemsBsdf& b, KlemsPart to, KlemsPart from) {
    auto& dst = b.m_parts[std::size_t(to)].value;
    const auto& src = b.m_parts[std::size_t(from)].value;
    if (!dst.empty() || src.empty()) return;
    const std::size_t n = std::size_t(b.m_basis.size());
    dst.assign(n * n, Rgb{});
    const bool out_front = to == KlemsPart::tb;  // tb: in on the back, out on the front
    for (std::size_t o = 0; o < n; ++o) {
      Vec3f out = b.m_basis.centre(int(o));
      if (!out_front) out.z = -out.z;  // bo_getvec()
      for (std::size_t i = 0; i < n; ++i) {
        const Vec3f c = b.m_basis.centre(int(i));
        const Vec3f in = out_front ? -c : Vec3f{-c.x, -c.y, c.z};  // bi_getvec(), fi_getvec()
        const int si = b.in_patch(from, out), so = b.out_patch(from, in);
        if (si >= 0 && so >= 0) dst[o * n + i] = src[std::size_t(so) * n + std::size_t(si)];
      }
    }
  }

  const std::string& m_shown;
  std::deque<std::pair<std::string, KlemsBasis>> m_bases;  // a deque: find_basis() hands out pointers
};

Expected<std::shared_ptr<const KlemsBsdf>> KlemsBsdf::parse(std::string_view bytes, const std::string& shown) {
  return KlemsReader(shown).read(bytes);
}

}  // namespace rod
