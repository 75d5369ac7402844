// Irradiance-cache record I/O: batch and cache-file round trips, the byte layout, every
// corruption and truncation refused, atomic saves, scene/settings hashes, record identity.
#include "rod/cache/record_io.h"

#include <bit>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <random>
#include <set>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <zlib.h>

#include "test_paths.h"

namespace rod {
namespace {

namespace fs = std::filesystem;
using Bytes = std::vector<std::uint8_t>;

std::uint32_t bits(float f) { return std::bit_cast<std::uint32_t>(f); }

/// Every field, bit for bit (NaN payloads and the sign of zero included).
bool identical(const IrradianceRecord& a, const IrradianceRecord& b) {
  const float fa[] = {a.position.x, a.position.y, a.position.z, a.normal.x, a.normal.y,
                      a.normal.z, a.value.r, a.value.g, a.value.b, a.radius, a.rot_gradient.x,
                      a.rot_gradient.y, a.rot_gradient.z, a.trans_gradient.x, a.trans_gradient.y,
                      a.trans_gradient.z, a.weight};
  const float fb[] = {b.position.x, b.position.y, b.position.z, b.normal.x, b.normal.y,
                      b.normal.z, b.value.r, b.value.g, b.value.b, b.radius, b.rot_gradient.x,
                      b.rot_gradient.y, b.rot_gradient.z, b.trans_gradient.x, b.trans_gradient.y,
                      b.trans_gradient.z, b.weight};
  for (int i = 0; i < 17; ++i)
    if (bits(fa[i]) != bits(fb[i])) return false;
  return a.corral == b.corral && a.level == b.level && a.reserved == b.reserved &&
         a.origin == b.origin;
}

void expect_identical(const std::vector<IrradianceRecord>& a,
                      const std::vector<IrradianceRecord>& b) {
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) EXPECT_TRUE(identical(a[i], b[i])) << "record " << i;
}

std::vector<IrradianceRecord> random_records(std::size_t n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-100.0f, 100.0f);
  std::normal_distribution<float> g(0.0f, 1.0f);
  std::vector<IrradianceRecord> records(n);
  for (IrradianceRecord& r : records) {
    r.position = {u(rng), u(rng), u(rng)};
    r.normal = normalize(Vec3f{g(rng), g(rng), g(rng) + 1e-3f});
    r.value = Rgb(std::abs(u(rng)), std::abs(u(rng)), std::abs(u(rng)));
    r.radius = std::abs(u(rng)) * 0.01f;
    r.rot_gradient = {g(rng), g(rng), g(rng)};
    r.trans_gradient = {g(rng), g(rng), g(rng)};
    r.corral = static_cast<std::uint16_t>(rng());
    r.level = static_cast<std::uint8_t>(rng() % 33);
    r.reserved = static_cast<std::uint8_t>(rng());
    r.origin = static_cast<std::uint32_t>(rng());
    r.weight = std::uniform_real_distribution<float>(0x1p-24f, 1.0f)(rng);
  }
  if (n > 0) {  // the corners of the value space
    IrradianceRecord& r = records[0];
    r.position = {-0.0f, std::numeric_limits<float>::denorm_min(),
                  std::numeric_limits<float>::max()};
    r.normal = {0.0f, -0.0f, -1.0f};
    r.value = Rgb(0.0f, std::numeric_limits<float>::min(), -std::numeric_limits<float>::max());
    r.radius = 0.0f;
    r.corral = 0xffff;
    r.level = kMaxRecordLevel;
    r.reserved = 0xff;
    r.origin = 0xffffffffu;
    r.weight = std::numeric_limits<float>::denorm_min();
  }
  if (n > 1) records[1].weight = 1.0f;
  return records;
}

Bytes read_bytes(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  return Bytes(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

void write_bytes(const fs::path& file, const Bytes& bytes) {
  std::ofstream(file, std::ios::binary)
      .write(reinterpret_cast<const char*>(bytes.data()),
             static_cast<std::streamsize>(bytes.size()));
}

std::vector<std::string> folder_entries(const fs::path& dir) {
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(dir)) names.push_back(e.path().filename().string());
  return names;
}

std::uint32_t le32(const Bytes& b, std::size_t at) {
  return b[at] | (b[at + 1] << 8) | (b[at + 2] << 16) | (std::uint32_t{b[at + 3]} << 24);
}

void put_le32(Bytes& b, std::size_t at, std::uint32_t v) {
  for (std::size_t i = 0; i < 4; ++i) b[at + i] = static_cast<std::uint8_t>(v >> (8 * i));
}

/// Recomputes the trailing CRC-32, so that a test reaches the checks behind it.
void fix_checksum(Bytes& b) {
  const std::size_t at = b.size() - 4;
  put_le32(b, at, static_cast<std::uint32_t>(::crc32(0L, b.data(), static_cast<uInt>(at))));
}

CacheFileHeader office_header() {
  return {0x0123456789abcdefull, hash_settings("-aa 0.1 -ad 1024 -as 512 -ar 64 -ab 2"),
          "-aa 0.1 -ad 1024 -as 512 -ar 64 -ab 2"};
}

// -------------------------------------------------------------------------------------
// Batches

TEST(RecordIoBatch, RoundTripIsBitExact) {
  const auto records = random_records(200, 1);
  const Bytes bytes = serialize_batch(records);
  EXPECT_EQ(bytes.size(), batch_bytes(records.size()));
  auto back = deserialize_batch(bytes);
  ASSERT_TRUE(back) << back.error().message;
  expect_identical(*back, records);
  EXPECT_EQ(serialize_batch(*back), bytes);
}

TEST(RecordIoBatch, EmptyBatchRoundTrips) {
  const Bytes bytes = serialize_batch({});
  EXPECT_EQ(bytes.size(), 14u);
  auto back = deserialize_batch(bytes);
  ASSERT_TRUE(back) << back.error().message;
  EXPECT_TRUE(back->empty());
}

TEST(RecordIoBatch, LayoutIsLittleEndianFieldByField) {
  IrradianceRecord r;
  r.position = {1.0f, -2.0f, 0.5f};
  r.normal = {0.0f, 0.0f, 1.0f};
  r.value = Rgb(0.25f, 3.0f, 4.0f);
  r.radius = 8.0f;
  r.rot_gradient = {1.0f, 2.0f, 3.0f};
  r.trans_gradient = {-1.0f, -2.0f, -3.0f};
  r.corral = 0x1234;
  r.level = 7;
  r.reserved = 0x5a;
  r.origin = 0xdeadbeef;
  r.weight = 0.25f;
  const Bytes b = serialize_batch(std::vector<IrradianceRecord>{r, r});
  ASSERT_EQ(b.size(), 10u + 2 * 76 + 4);
  EXPECT_EQ(std::string(b.begin(), b.begin() + 4), "RODB");
  EXPECT_EQ(b[4], 2);  // version 2, little-endian
  EXPECT_EQ(b[5], 0);
  EXPECT_EQ(le32(b, 6), 2u);
  const float expected[] = {1, -2, 0.5f, 0, 0, 1, 0.25f, 3, 4, 8, 1, 2, 3, -1, -2, -3};
  for (std::size_t k = 0; k < 2; ++k) {
    const std::size_t at = 10 + 76 * k;
    for (std::size_t i = 0; i < 16; ++i) EXPECT_EQ(le32(b, at + 4 * i), bits(expected[i])) << i;
    EXPECT_EQ(b[at + 64], 0x34);
    EXPECT_EQ(b[at + 65], 0x12);
    EXPECT_EQ(b[at + 66], 7);
    EXPECT_EQ(b[at + 67], 0x5a);
    EXPECT_EQ(le32(b, at + 68), 0xdeadbeefu);
    EXPECT_EQ(le32(b, at + 72), bits(0.25f));
  }
  EXPECT_EQ(le32(b, b.size() - 4), ::crc32(0L, b.data(), static_cast<uInt>(b.size() - 4)));
}

TEST(RecordIoBatch, EveryByteFlipIsDetected) {
  const Bytes good = serialize_batch(random_records(3, 2));
  for (std::size_t i = 0; i < good.size(); ++i) {
    for (const std::uint8_t mask : {0x01, 0x80, 0xff}) {
      Bytes bad = good;
      bad[i] ^= mask;
      auto r = deserialize_batch(bad);
      ASSERT_FALSE(r) << "byte " << i << " ^ " << int(mask) << " accepted";
      EXPECT_EQ(r.error().message.rfind("cache batch: ", 0), 0u) << r.error().message;
    }
  }
}

TEST(RecordIoBatch, EveryTruncationIsDetected) {
  const Bytes good = serialize_batch(random_records(3, 3));
  for (std::size_t n = 0; n < good.size(); ++n) {
    auto r = deserialize_batch(std::span(good).first(n));
    ASSERT_FALSE(r) << n << " bytes accepted";
    EXPECT_EQ(r.error().code, ErrorCode::invalid_input);
    EXPECT_NE(r.error().message.find("truncated at byte " + std::to_string(n)), std::string::npos)
        << r.error().message;
  }
}

TEST(RecordIoBatch, TruncationMessageNamesByteAndRecord) {
  const Bytes good = serialize_batch(random_records(40, 4));
  const std::size_t cut = 10 + 76 * 16 + 5;  // inside the 17th record
  auto r = deserialize_batch(std::span(good).first(cut));
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().message, "cache batch: truncated at byte 1231: in record 17 of 40");
  auto c = deserialize_batch(std::span(good).first(good.size() - 1));
  ASSERT_FALSE(c);
  EXPECT_EQ(c.error().message,
            "cache batch: truncated at byte 3053: in the checksum after 40 records");
}

TEST(RecordIoBatch, TrailingBytesAreRefused) {
  Bytes b = serialize_batch(random_records(2, 5));
  b.push_back(0);
  auto r = deserialize_batch(b);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("1 trailing bytes at byte 166"), std::string::npos)
      << r.error().message;
}

TEST(RecordIoBatch, WrongMagicAndVersionAreRefused) {
  Bytes b = serialize_batch(random_records(1, 6));
  Bytes magic = b;
  magic[3] = 'X';
  auto m = deserialize_batch(magic);
  ASSERT_FALSE(m);
  EXPECT_NE(m.error().message.find("wrong magic at byte 0"), std::string::npos);
  EXPECT_FALSE(deserialize_batch(Bytes{'R', 'O', 'D', 'I', 'C'}));  // a cache file is no batch
  for (const std::uint8_t other : {1, 3}) {  // 1: the 72-byte records without a weight
    Bytes version = b;
    version[4] = other;
    fix_checksum(version);
    auto v = deserialize_batch(version);
    ASSERT_FALSE(v);
    EXPECT_EQ(v.error().code, ErrorCode::unsupported);
    EXPECT_NE(v.error().message.find("format version " + std::to_string(other) + " at byte 4"),
              std::string::npos)
        << v.error().message;
  }
}

TEST(RecordIoBatch, HugeCountInTinyBufferIsRefusedWithoutAllocating) {
  for (const std::uint32_t count : {0xffffffffu, 0x7fffffffu, 1u << 24, 2u}) {
    Bytes b = {'R', 'O', 'D', 'B', 2, 0, 0, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8};
    put_le32(b, 6, count);
    auto r = deserialize_batch(b);  // reserving `count` records would throw or abort
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error().message,
              "cache batch: truncated at byte 18: in record 1 of " + std::to_string(count));
  }
}

TEST(RecordIoBatch, InvalidRecordsAreRefusedWithFieldAndOffset) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const float inf = std::numeric_limits<float>::infinity();
  struct Case {
    const char* field;
    void (*spoil)(IrradianceRecord&, float nan, float inf);
  };
  const Case cases[] = {
      {"position", [](IrradianceRecord& r, float n, float) { r.position.y = n; }},
      {"position", [](IrradianceRecord& r, float, float i) { r.position.z = -i; }},
      {"normal", [](IrradianceRecord& r, float n, float) { r.normal.x = n; }},
      {"normal", [](IrradianceRecord& r, float, float) { r.normal = {0, 0, 1.0011f}; }},
      {"normal", [](IrradianceRecord& r, float, float) { r.normal = {0, 0, 0}; }},
      {"value", [](IrradianceRecord& r, float, float i) { r.value.g = i; }},
      {"radius", [](IrradianceRecord& r, float, float) { r.radius = -1e-6f; }},
      {"radius", [](IrradianceRecord& r, float n, float) { r.radius = n; }},
      {"radius", [](IrradianceRecord& r, float, float i) { r.radius = i; }},
      {"rotational gradient", [](IrradianceRecord& r, float n, float) { r.rot_gradient.z = n; }},
      {"translational gradient",
       [](IrradianceRecord& r, float, float i) { r.trans_gradient.x = i; }},
      {"level", [](IrradianceRecord& r, float, float) { r.level = 33; }},
      {"weight", [](IrradianceRecord& r, float, float) { r.weight = 0; }},
      {"weight", [](IrradianceRecord& r, float, float) { r.weight = -0.5f; }},
      {"weight", [](IrradianceRecord& r, float, float) { r.weight = 1.0001f; }},
      {"weight", [](IrradianceRecord& r, float n, float) { r.weight = n; }},
  };
  for (const Case& c : cases) {
    auto records = random_records(3, 7);
    c.spoil(records[1], nan, inf);
    EXPECT_FALSE(check_record(records[1]));
    auto r = deserialize_batch(serialize_batch(records));
    ASSERT_FALSE(r) << c.field;
    EXPECT_EQ(r.error().code, ErrorCode::invalid_input);
    const std::string& m = r.error().message;
    EXPECT_EQ(m.rfind("cache batch: record 2 of 3 at byte 86: ", 0), 0u) << m;
    EXPECT_NE(m.find(c.field), std::string::npos) << m;
  }
}

TEST(RecordIoBatch, NormalWithinToleranceAndZeroRadiusAreAccepted) {
  auto records = random_records(2, 8);
  records[0].normal = {0.0f, 0.0f, 1.0009f};
  records[1].normal = {0.0f, 0.9991f, 0.0f};
  records[1].radius = -0.0f;
  EXPECT_TRUE(check_record(records[0]));
  EXPECT_TRUE(check_record(records[1]));
  auto r = deserialize_batch(serialize_batch(records));
  ASSERT_TRUE(r) << r.error().message;
  expect_identical(*r, records);
}

TEST(RecordIoBatch, RandomAndMutatedBytesNeverCrash) {
  std::mt19937 rng(9);
  const Bytes good = serialize_batch(random_records(4, 9));
  for (int trial = 0; trial < 20000; ++trial) {
    Bytes b = good;
    const int edits = 1 + static_cast<int>(rng() % 8);
    for (int e = 0; e < edits; ++e) b[rng() % b.size()] = static_cast<std::uint8_t>(rng());
    if (trial % 2) fix_checksum(b);  // reach the record checks
    auto r = deserialize_batch(b);
    if (r) {
      EXPECT_EQ(serialize_batch(*r), b);  // what is accepted is canonical
    }
  }
}

// -------------------------------------------------------------------------------------
// Cache files

TEST(RecordIoCacheFile, RoundTripIsBitExact) {
  const fs::path dir = test::temp_dir("CacheFileRoundTrip");
  const auto records = random_records(500, 10);
  const fs::path file = dir / "office.amb";
  ASSERT_TRUE(save_cache_file(file, office_header(), records));
  auto back = load_cache_file(file, office_header());
  ASSERT_TRUE(back) << back.error().message;
  expect_identical(*back, records);
  auto parsed = parse_cache_file_bytes(read_bytes(file), "office.amb");
  ASSERT_TRUE(parsed) << parsed.error().message;
  EXPECT_EQ(parsed->header.description, office_header().description);
  EXPECT_EQ(parsed->header.scene_hash, office_header().scene_hash);
  EXPECT_EQ(parsed->header.settings_hash, office_header().settings_hash);
  EXPECT_EQ(folder_entries(dir), std::vector<std::string>{"office.amb"});  // no temporary left
}

TEST(RecordIoCacheFile, LayoutMatchesTheHeaderTable) {
  const auto records = random_records(3, 11);
  const CacheFileHeader h = office_header();
  auto b = cache_file_bytes(h, records);
  ASSERT_TRUE(b) << b.error().message;
  const std::size_t d = h.description.size();
  ASSERT_EQ(b->size(), 27 + d + 4 + 3 * 76 + 4);
  EXPECT_EQ(std::string(b->begin(), b->begin() + 5), "RODIC");
  EXPECT_EQ((*b)[5], 2);
  EXPECT_EQ((*b)[6], 0);
  std::uint64_t scene = 0, settings = 0;
  for (int i = 7; i >= 0; --i) {
    scene = (scene << 8) | (*b)[7 + static_cast<std::size_t>(i)];
    settings = (settings << 8) | (*b)[15 + static_cast<std::size_t>(i)];
  }
  EXPECT_EQ(scene, h.scene_hash);
  EXPECT_EQ(settings, h.settings_hash);
  EXPECT_EQ(le32(*b, 23), d);
  EXPECT_EQ(std::string(b->begin() + 27, b->begin() + 27 + static_cast<long>(d)), h.description);
  EXPECT_EQ(le32(*b, 27 + d), 3u);
  const Bytes batch = serialize_batch(records);  // the same record encoding as a batch
  EXPECT_TRUE(
      std::equal(batch.begin() + 10, batch.end() - 4, b->begin() + 31 + static_cast<long>(d)));
  EXPECT_EQ(le32(*b, b->size() - 4), ::crc32(0L, b->data(), static_cast<uInt>(b->size() - 4)));
}

TEST(RecordIoCacheFile, MissingFileIsNotFound) {
  const fs::path dir = test::temp_dir("CacheFileMissing");
  auto r = load_cache_file(dir / "none.amb", office_header());
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, ErrorCode::not_found);
  EXPECT_NE(r.error().message.find("none.amb"), std::string::npos);
}

TEST(RecordIoCacheFile, FileForAnotherSceneIsRefused) {
  const fs::path dir = test::temp_dir("CacheFileOtherScene");
  const fs::path file = dir / "office.amb";
  ASSERT_TRUE(save_cache_file(file, office_header(), random_records(5, 12)));
  CacheFileHeader other = office_header();
  other.scene_hash ^= 1;
  auto r = load_cache_file(file, other);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, ErrorCode::invalid_input);
  const std::string& m = r.error().message;
  EXPECT_EQ(m.rfind(file.string() + ": cache made for another scene", 0), 0u) << m;
  EXPECT_NE(m.find("-af"), std::string::npos) << m;
}

TEST(RecordIoCacheFile, FileForOtherSettingsIsRefusedQuotingBoth) {
  const fs::path dir = test::temp_dir("CacheFileOtherSettings");
  const fs::path file = dir / "office.amb";
  ASSERT_TRUE(save_cache_file(file, office_header(), random_records(5, 13)));
  CacheFileHeader other = office_header();
  other.description = "-aa 0.2 -ad 1024 -as 512 -ar 64 -ab 2";
  other.settings_hash = hash_settings(other.description);
  auto r = load_cache_file(file, other);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().message,
            file.string() +
                ": cache made for other ambient settings (-aa 0.1 -ad 1024 -as 512 -ar 64 -ab 2), "
                "not -aa 0.2 -ad 1024 -as 512 -ar 64 -ab 2; delete it or use another -af file");
}

TEST(RecordIoCacheFile, AFileOfAnotherFormatVersionIsRefusedSayingWhatToDo) {
  auto good = cache_file_bytes(office_header(), random_records(2, 14));
  ASSERT_TRUE(good) << good.error().message;
  for (const std::uint8_t other : {1, 3}) {  // 1: 72-byte records without a weight
    Bytes b = *good;
    b[5] = other;
    fix_checksum(b);
    auto r = parse_cache_file_bytes(b, "office.amb");
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error().code, ErrorCode::unsupported);
    EXPECT_EQ(r.error().message,
              "office.amb: format version " + std::to_string(other) +
                  " at byte 5, this build reads version 2; it was made by " +
                  (other == 1 ? "an older RoD: remove it and the cache is made anew" : "a newer RoD"));
  }
}

TEST(RecordIoCacheFile, EveryByteFlipIsDetected) {
  auto good = cache_file_bytes(office_header(), random_records(2, 14));
  ASSERT_TRUE(good);
  for (std::size_t i = 0; i < good->size(); ++i) {
    for (const std::uint8_t mask : {0x01, 0x80, 0xff}) {
      Bytes bad = *good;
      bad[i] ^= mask;
      auto r = parse_cache_file_bytes(bad, "office.amb");
      ASSERT_FALSE(r) << "byte " << i << " ^ " << int(mask) << " accepted";
      EXPECT_EQ(r.error().message.rfind("office.amb: ", 0), 0u) << r.error().message;
      EXPECT_NE(r.error().message.find("byte"), std::string::npos) << r.error().message;
    }
  }
}

TEST(RecordIoCacheFile, EveryTruncationIsDetected) {
  auto good = cache_file_bytes(office_header(), random_records(2, 15));
  ASSERT_TRUE(good);
  for (std::size_t n = 0; n < good->size(); ++n) {
    auto r = parse_cache_file_bytes(std::span(*good).first(n), "office.amb");
    ASSERT_FALSE(r) << n << " bytes accepted";
    const std::string start = "office.amb: truncated at byte " + std::to_string(n) + ": ";
    EXPECT_EQ(r.error().message.rfind(start, 0), 0u) << r.error().message;
  }
  // And through the file, the name as given.
  const fs::path dir = test::temp_dir("CacheFileTruncated");
  write_bytes(dir / "cut.amb", Bytes(good->begin(), good->begin() + 40));
  auto r = load_cache_file(dir / "cut.amb", office_header());
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().message.rfind((dir / "cut.amb").string() + ": truncated at byte 40: ", 0), 0u)
      << r.error().message;
}

TEST(RecordIoCacheFile, HugeDeclaredCountsAreRefusedWithoutAllocating) {
  auto good = cache_file_bytes(CacheFileHeader{1, 2, "x"}, {});
  ASSERT_TRUE(good);
  const std::size_t count_at = 27 + 1;
  for (const std::uint32_t count : {0xffffffffu, kMaxCacheFileRecords + 1}) {
    Bytes b = *good;
    put_le32(b, count_at, count);
    auto r = parse_cache_file_bytes(b, "big.amb");
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error().code, ErrorCode::limit_exceeded) << r.error().message;
  }
  Bytes b = *good;
  put_le32(b, count_at, kMaxCacheFileRecords);  // allowed, but the bytes are not there
  auto r = parse_cache_file_bytes(b, "big.amb");
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().message, "big.amb: truncated at byte 36: in record 1 of 16777216");
  Bytes d = *good;
  put_le32(d, 23, 0xfffffff0u);  // description length
  auto rd = parse_cache_file_bytes(d, "big.amb");
  ASSERT_FALSE(rd);
  EXPECT_EQ(rd.error().code, ErrorCode::limit_exceeded);
  EXPECT_NE(rd.error().message.find("at byte 23"), std::string::npos) << rd.error().message;
}

TEST(RecordIoCacheFile, FailedSaveIntoMissingFolderLeavesNothing) {
  const fs::path dir = test::temp_dir("CacheFileMissingFolder");
  auto r = save_cache_file(dir / "no" / "such.amb", office_header(), random_records(3, 16));
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, ErrorCode::io);
  EXPECT_NE(r.error().message.find("such.amb"), std::string::npos);
  EXPECT_TRUE(folder_entries(dir).empty());
}

TEST(RecordIoCacheFile, FailedRenameLeavesNoTemporary) {
  const fs::path dir = test::temp_dir("CacheFileFailedRename");
  fs::create_directories(dir / "busy.amb" / "inside");  // a folder cannot be replaced by a file
  auto r = save_cache_file(dir / "busy.amb", office_header(), random_records(3, 17));
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, ErrorCode::io);
  EXPECT_EQ(folder_entries(dir), std::vector<std::string>{"busy.amb"});
}

TEST(RecordIoCacheFile, SaveReplacesAnOldFile) {
  const fs::path dir = test::temp_dir("CacheFileReplace");
  const fs::path file = dir / "office.amb";
  ASSERT_TRUE(save_cache_file(file, office_header(), random_records(50, 18)));
  const auto second = random_records(7, 19);
  ASSERT_TRUE(save_cache_file(file, office_header(), second));
  auto back = load_cache_file(file, office_header());
  ASSERT_TRUE(back) << back.error().message;
  expect_identical(*back, second);
  EXPECT_EQ(folder_entries(dir), std::vector<std::string>{"office.amb"});
}

TEST(RecordIoCacheFile, SaveRefusesWhatLoadWouldRefuse) {
  const fs::path dir = test::temp_dir("CacheFileRefuse");
  CacheFileHeader h = office_header();
  h.description = std::string(kMaxDescriptionBytes + 1, 'a');
  auto a = save_cache_file(dir / "a.amb", h, {});
  ASSERT_FALSE(a);
  EXPECT_EQ(a.error().code, ErrorCode::limit_exceeded);
  h.description = "two\nlines";
  EXPECT_FALSE(save_cache_file(dir / "b.amb", h, {}));
  auto records = random_records(3, 20);
  records[2].radius = -1.0f;
  auto c = save_cache_file(dir / "c.amb", office_header(), records);
  ASSERT_FALSE(c);
  EXPECT_NE(c.error().message.find("record 3 of 3"), std::string::npos) << c.error().message;
  EXPECT_TRUE(folder_entries(dir).empty());
  h.description = std::string(kMaxDescriptionBytes, 'a');  // the limit itself is fine
  ASSERT_TRUE(save_cache_file(dir / "d.amb", h, {}));
  EXPECT_TRUE(load_cache_file(dir / "d.amb", h));
}

// -------------------------------------------------------------------------------------
// Hashes and record identity

TEST(RecordIoHash, SettingsHashIsFnv1a64) {
  // Test vectors of the FNV reference (Noll, "FNV Hash", test_fnv.c).
  EXPECT_EQ(hash_settings(""), 0xcbf29ce484222325ull);
  EXPECT_EQ(hash_settings("a"), 0xaf63dc4c8601ec8cull);
  EXPECT_EQ(hash_settings("foobar"), 0x85944171f73967e8ull);
}

TEST(RecordIoHash, SceneHashFollowsContentNameAndOrder) {
  const fs::path dir = test::temp_dir("SceneHash");
  fs::create_directories(dir / "moved");
  write_bytes(dir / "a.rad", Bytes{'v', 'o', 'i', 'd'});
  write_bytes(dir / "b.rad", Bytes{'x'});
  write_bytes(dir / "c.rad", Bytes{'v', 'o', 'i', 'd'});
  write_bytes(dir / "moved" / "a.rad", Bytes{'v', 'o', 'i', 'd'});
  write_bytes(dir / "a2.rad", Bytes{'v', 'o', 'i', 'e'});
  const auto h = [](std::vector<fs::path> files) {
    auto r = hash_scene_files(files);
    EXPECT_TRUE(r) << r.error().message;
    return r ? *r : 0;
  };
  const std::uint64_t ab = h({dir / "a.rad", dir / "b.rad"});
  EXPECT_EQ(ab, h({dir / "a.rad", dir / "b.rad"}));
  EXPECT_EQ(ab, h({dir / "moved" / "a.rad", dir / "b.rad"}));  // folder does not count
  EXPECT_NE(ab, h({dir / "b.rad", dir / "a.rad"}));            // order does
  EXPECT_NE(ab, h({dir / "c.rad", dir / "b.rad"}));            // the name does
  EXPECT_NE(h({dir / "a.rad"}), h({dir / "a2.rad"}));
  write_bytes(dir / "a2.rad", Bytes{'v', 'o', 'i', 'd'});
  EXPECT_NE(h({dir / "a.rad"}), h({dir / "a2.rad"}));  // same content, other name
  write_bytes(dir / "moved" / "a.rad", Bytes{'v', 'o', 'i', 'D'});
  EXPECT_NE(ab, h({dir / "moved" / "a.rad", dir / "b.rad"}));  // one byte of content
  auto missing = hash_scene_files(std::vector<fs::path>{dir / "a.rad", dir / "gone.rad"});
  ASSERT_FALSE(missing);
  EXPECT_EQ(missing.error().code, ErrorCode::not_found);
  EXPECT_NE(missing.error().message.find("gone.rad"), std::string::npos);
}

TEST(RecordIoSameRecord, KeyAgreesWithSameRecord) {
  const auto records = random_records(1, 21);
  const IrradianceRecord a = records[0];
  IrradianceRecord b = a;  // other value, radius, gradients, origin: still the same record
  b.value = Rgb(9.0f);
  b.radius = 123.0f;
  b.rot_gradient = {1, 1, 1};
  b.trans_gradient = {2, 2, 2};
  b.corral = 0;
  b.origin = 77;
  EXPECT_TRUE(same_record(a, b));
  EXPECT_EQ(record_key(a), record_key(b));
  IrradianceRecord c = a;
  c.position.x = std::nextafter(c.position.x, 1e30f);
  EXPECT_FALSE(same_record(a, c));
  EXPECT_NE(record_key(a), record_key(c));
  IrradianceRecord d = a;
  d.level = static_cast<std::uint8_t>(a.level ^ 1);
  EXPECT_FALSE(same_record(a, d));
  EXPECT_NE(record_key(a), record_key(d));
  IrradianceRecord z1, z2;  // +0 and -0 differ in bits
  z2.position.y = -0.0f;
  EXPECT_FALSE(same_record(z1, z2));
  IrradianceRecord n1, n2;  // a NaN is the same as itself
  n1.normal.x = n2.normal.x = std::numeric_limits<float>::quiet_NaN();
  EXPECT_TRUE(same_record(n1, n2));
  EXPECT_EQ(record_key(n1), record_key(n2));
}

TEST(RecordIoSameRecord, KeysOfAGridDoNotCollide) {
  std::set<std::uint64_t> keys;
  std::set<std::uint64_t> low_bits;  // a hash table indexes by the low bits
  for (int x = 0; x < 32; ++x)
    for (int y = 0; y < 32; ++y)
      for (int z = 0; z < 16; ++z) {
        IrradianceRecord r;
        r.position = {0.1f * float(x), 0.1f * float(y), 0.1f * float(z)};
        r.normal = {0, 0, 1};
        const std::uint64_t k = record_key(r);
        keys.insert(k);
        low_bits.insert(k & 0xffff);
      }
  EXPECT_EQ(keys.size(), 32u * 32u * 16u);
  // 16384 keys thrown at random into 65536 buckets fill 65536 (1 - e^{-1/4}) = 14497 of
  // them on average (standard deviation ~ 60); a hash weak in its low bits fills far fewer.
  EXPECT_GT(low_bits.size(), 14200u);
}

}  // namespace
}  // namespace rod
