// The farm with real processes on loopback (rod-server, rod-worker, the rod CLI), and
// the faults real farms suffer: a worker killed with SIGKILL in the middle of a tile, a
// scheduler killed and restarted mid-job. The images must come out bit-identical to a
// local `rod render` (path: each pixel's samples depend only on seed, frame, pixel and
// sample), and a restarted scheduler must not render a committed tile again.
#include <gtest/gtest.h>

#include <signal.h>
#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <fstream>
#include <map>
#include <sstream>
#include <thread>

#include <nlohmann/json.hpp>

#include "farm_test_support.h"
#include "rod/cache/record_io.h"
#include "rod/image/image_io.h"

extern char** environ;

namespace rod::test {
namespace {

namespace fs = std::filesystem;

std::string slurp(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

/// A child process with stdout and stderr in files; SIGKILLed if still running at the end.
class Process {
 public:
  Process(std::vector<std::string> args, const fs::path& log_stem) : m_out(log_stem.string() + ".out") {
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_addopen(&actions, 1, m_out.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    const std::string err = log_stem.string() + ".err";
    posix_spawn_file_actions_addopen(&actions, 2, err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    EXPECT_EQ(posix_spawn(&m_pid, argv[0], &actions, nullptr, argv.data(), environ), 0) << args[0];
    posix_spawn_file_actions_destroy(&actions);
  }
  ~Process() { kill(SIGKILL); }
  void kill(int sig) {
    if (m_pid <= 0) return;
    ::kill(m_pid, sig);
    int status = 0;
    ::waitpid(m_pid, &status, 0);
    m_pid = 0;
  }
  std::string out() const { return slurp(m_out); }
  pid_t pid() const { return m_pid; }
  /// Waits up to 30 s for the process to end by itself: its exit status; -1 if a signal
  /// ended it or it was still running (then it is killed).
  int wait() {
    int status = 0;
    for (int k = 0; k < 3000 && m_pid > 0; ++k) {
      const pid_t done = ::waitpid(m_pid, &status, WNOHANG);
      if (done == m_pid) {
        m_pid = 0;
        return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
      }
      if (done < 0) return -1;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    kill(SIGKILL);
    return -1;
  }

 private:
  pid_t m_pid = 0;
  fs::path m_out;
};

/// rod-server on `port` (0: a free one), store in `store`; waits for its port line.
struct ServerProcess {
  std::unique_ptr<Process> process;
  int port = 0;
  ServerProcess(const fs::path& store, const fs::path& logs, int wanted_port, bool duplicates = true) {
    std::vector<std::string> args = {ROD_SERVER_PATH, "--listen", fmt::format("127.0.0.1:{}", wanted_port),
                                     "--store", store.string(), "--lease-seconds", "20", "--heartbeat-seconds", "1"};
    if (!duplicates) args.push_back("--no-duplicates");
    process = std::make_unique<Process>(args, logs);
    EXPECT_TRUE(eventually([&] {
      const std::string out = process->out();
      const auto at = out.find("listening on port ");
      if (at == std::string::npos) return false;
      port = std::atoi(out.c_str() + at + 18);
      return port > 0;
    })) << slurp(logs.string() + ".err");
  }
  std::string address() const { return fmt::format("127.0.0.1:{}", port); }
};

std::unique_ptr<Process> start_worker(const std::string& address, const std::string& id, const fs::path& dir) {
  return std::make_unique<Process>(
      std::vector<std::string>{ROD_WORKER_PATH, "--server", address, "--id", id, "--threads", "1", "--cache-dir",
                               (dir / ("cache-" + id)).string()},
      dir / id);
}

v1::JobStatus status_of(const std::string& address, const std::string& id) {
  auto channel = grpc::CreateChannel(address, grpc::InsecureChannelCredentials());
  auto stub = v1::RenderService::NewStub(channel);
  grpc::ClientContext c;
  c.set_deadline(std::chrono::system_clock::now() + 2s);
  v1::GetJobRequest request;
  request.set_job_id(id);
  v1::GetJobResponse response;
  if (!stub->GetJob(&c, request, &response).ok()) return {};
  return response.status();
}

/// The render both the farm and `rod render` make (about 2 s on one core).
const std::string kRenderArgs =
    "small.rad " + std::string(kSmallView) + " -x 96 -y 96 --spp 96 -lr -1 --tiles 16";

/// Renders locally with `rod render` and returns the image.
Image local_render(const fs::path& dir) {
  const CliRun r = run_cli("render " + kRenderArgs + " -o local.exr -q", dir);
  EXPECT_EQ(r.status, 0) << r.err;
  auto image = read_image(dir / "local.exr");
  EXPECT_TRUE(image) << image.error().message;
  return image ? *image : Image{};
}

std::size_t values_that_differ(const Image& a, const Image& b) {
  if (a.rgb.size() != b.rgb.size()) return std::max(a.rgb.size(), b.rgb.size());
  std::size_t n = 0;
  for (std::size_t i = 0; i < a.rgb.size(); ++i) n += a.rgb[i] != b.rgb[i];
  return n;
}

TEST(FarmSystem, WorkerKilledMidTileLosesNothingAndTheImageIsBitIdentical) {
  const fs::path dir = test_dir();
  write_text(dir / "small.rad", kSmallScene);
  ServerProcess server(dir / "store", dir / "server", 0);
  auto victim = start_worker(server.address(), "victim", dir);
  auto survivor = start_worker(server.address(), "survivor", dir);
  const CliRun submitted = run_cli("submit " + kRenderArgs + " -q --server " + server.address(), dir);
  ASSERT_EQ(submitted.status, 0) << submitted.err;
  const std::string id = submitted.out.substr(0, submitted.out.find('\n'));
  ASSERT_EQ(id.front(), 'j') << submitted.out;
  // Once tiles are flowing both workers hold a lease: the victim dies in a tile.
  ASSERT_TRUE(eventually([&] { return status_of(server.address(), id).tiles_done() >= 3; }, 60s));
  ASSERT_LT(status_of(server.address(), id).tiles_done(), 16u) << "the job ended before the kill";
  victim->kill(SIGKILL);
  const CliRun watched = run_cli("watch " + id + " -q --server " + server.address(), dir);
  EXPECT_EQ(watched.status, 0) << watched.out << watched.err;
  EXPECT_NE(watched.out.find("DONE"), std::string::npos) << watched.out;
  const CliRun fetched = run_cli("fetch " + id + " -o results --server " + server.address(), dir);
  ASSERT_EQ(fetched.status, 0) << fetched.err;
  auto farm_image = read_image(dir / "results" / "frame_0000.exr");
  ASSERT_TRUE(farm_image) << fetched.out;
  EXPECT_EQ(values_that_differ(*farm_image, local_render(dir)), 0u);
  const auto stats = nlohmann::json::parse(slurp(dir / "results" / "stats.json"));
  EXPECT_EQ(stats["frames"][0]["tiles"], 16);
}

TEST(FarmSystem, SchedulerKilledAndRestartedResumesWithoutRenderingCommittedTiles) {
  const fs::path dir = test_dir();
  write_text(dir / "small.rad", kSmallScene);
  auto server = std::make_unique<ServerProcess>(dir / "store", dir / "server1", 0, false);
  const int port = server->port;
  auto worker = start_worker(server->address(), "w", dir);
  const CliRun submitted = run_cli("submit " + kRenderArgs + " -q --server " + server->address(), dir);
  ASSERT_EQ(submitted.status, 0) << submitted.err;
  const std::string id = submitted.out.substr(0, submitted.out.find('\n'));
  std::uint64_t seen = 0;
  ASSERT_TRUE(eventually([&] { return (seen = status_of(server->address(), id).tiles_done()) >= 4; }, 60s));
  ASSERT_LT(seen, 16u) << "the job ended before the kill";
  server->process->kill(SIGKILL);
  server = std::make_unique<ServerProcess>(dir / "store", dir / "server2", port, false);
  ASSERT_EQ(server->port, port);
  const std::uint64_t kept = status_of(server->address(), id).tiles_done();
  EXPECT_GE(kept, seen);  // every tile it had reported done was committed
  const CliRun watched = run_cli("watch " + id + " -q --server " + server->address(), dir);
  EXPECT_EQ(watched.status, 0) << watched.out << watched.err;
  const CliRun fetched = run_cli("fetch " + id + " -o results --server " + server->address(), dir);
  ASSERT_EQ(fetched.status, 0) << fetched.err;
  const auto stats = nlohmann::json::parse(slurp(dir / "results" / "stats.json"));
  // The restarted scheduler leased only the tiles that were not committed (the worker
  // reconnected by itself; duplicates are off, so no tile was leased twice).
  EXPECT_EQ(stats["scheduler"]["leases_this_run"].get<std::uint64_t>(), 16 - kept);
  // Over both runs: 16 tiles, plus the tiles in flight at the kill whose leases had been
  // stored: the worker holds two at most, one rendering and one ready (--prefetch 1).
  const auto leased = stats["tiles_leased"].get<std::uint64_t>();
  EXPECT_GE(leased, 16u);
  EXPECT_LE(leased, 18u);
  auto farm_image = read_image(dir / "results" / "frame_0000.exr");
  ASSERT_TRUE(farm_image);
  EXPECT_EQ(values_that_differ(*farm_image, local_render(dir)), 0u);
}

TEST(FarmSystem, ASecondSchedulerOnAStoreInUseIsRefusedWithExitStatus2) {
  const fs::path dir = test_dir();
  ServerProcess first(dir / "store", dir / "first", 0);
  ASSERT_GT(first.port, 0);
  Process second({ROD_SERVER_PATH, "--listen", "127.0.0.1:0", "--store", (dir / "store").string()}, dir / "second");
  EXPECT_EQ(second.wait(), 2);
  const std::string err = slurp(dir / "second.err");
  EXPECT_NE(err.find("in use by another scheduler (process " + std::to_string(first.process->pid()) + ")"),
            std::string::npos)
      << err;
  EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
  // The first is unharmed: it still answers.
  const CliRun jobs = run_cli("jobs --server " + first.address(), dir);
  EXPECT_EQ(jobs.status, 0) << jobs.err;
}

TEST(FarmSystem, EmbeddedFarmWritesWhatRodRenderWrites) {
  const fs::path dir = test_dir();
  write_text(dir / "small.rad", kSmallScene);
  const CliRun farm = run_cli("farm " + kRenderArgs + " --workers 2 -q -o farm.exr -o farm.png", dir);
  ASSERT_EQ(farm.status, 0) << farm.err;
  auto farm_image = read_image(dir / "farm.exr");
  ASSERT_TRUE(farm_image);
  EXPECT_EQ(values_that_differ(*farm_image, local_render(dir)), 0u);
  EXPECT_TRUE(fs::exists(dir / "farm.png"));
}

// A pattern's function file travels with the job: the farm's image is the local one, and
// differs from the plain scene's.
TEST(FarmSystem, EmbeddedFarmCarriesAPatternsFunctionFile) {
  const fs::path dir = test_dir();
  write_text(dir / "stripes.cal", "stripe = if(sin(PI * Px / A1), 1, 0.2);\n");
  write_text(dir / "small.rad", std::string("void brightfunc stripes 2 stripe stripes.cal 0 1 0.5\n"
                                            "stripes plastic striped 0 0 5 .5 .5 .5 0 0\n") +
                                    kSmallScene + "striped polygon floor2 0 0 12 -3 -3 0.01  3 -3 0.01  3 3 0.01  -3 3 0.01\n");
  const CliRun farm = run_cli("farm " + kRenderArgs + " --workers 1 -q -o farm.exr", dir);
  ASSERT_EQ(farm.status, 0) << farm.err;
  auto farm_image = read_image(dir / "farm.exr");
  ASSERT_TRUE(farm_image);
  const Image local = local_render(dir);
  EXPECT_EQ(values_that_differ(*farm_image, local), 0u);
  write_text(dir / "stripes.cal", "stripe = 1;\n");
  EXPECT_GT(values_that_differ(local_render(dir), local), local.rgb.size() / 10);
}

/// The names of the files in `dir`, sorted.
std::vector<std::string> file_names(const fs::path& dir) {
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(dir)) names.push_back(e.path().filename().string());
  std::sort(names.begin(), names.end());
  return names;
}

// --maps on the farm: the scheduler plans the frame, so it writes the maps; rod farm puts
// them where rod render does, under the same names, with the same values (selective,
// uniform and adaptive jobs; adaptive: the second pass's rpp_extra and tiles_extra, the
// first pass's cost from the workers, and an image bit-identical to rod render's, its two
// passes planned, rendered and merged apart).
TEST(FarmSystem, EmbeddedFarmWritesTheMapsRodRenderWrites) {
  const fs::path dir = test_dir();
  write_text(dir / "small.rad", kSmallScene);
  for (const std::string mode :
       {"--importance saliency --max-rpp 4", "--spp 2", "--importance adaptive --max-rpp 4 --budget-rpp 3"}) {
    SCOPED_TRACE(mode);
    const std::string args = "small.rad " + std::string(kSmallView) + " -x 48 -y 40 --tiles 8 -q " + mode;
    fs::remove_all(dir / "local_maps");
    fs::remove_all(dir / "farm_maps");
    const CliRun local = run_cli("render " + args + " -o local.exr --maps local_maps", dir);
    ASSERT_EQ(local.status, 0) << local.err;
    const CliRun farm = run_cli("farm " + args + " --workers 1 -o farm.exr --maps farm_maps", dir);
    ASSERT_EQ(farm.status, 0) << farm.err;
    const auto names = file_names(dir / "local_maps");
    EXPECT_EQ(file_names(dir / "farm_maps"), names);
    EXPECT_NE(std::find(names.begin(), names.end(), "estimate.exr"), names.end());
    EXPECT_NE(std::find(names.begin(), names.end(), "tiles.png"), names.end());
    if (mode.find("adaptive") != std::string::npos) {
      EXPECT_NE(std::find(names.begin(), names.end(), "rpp_extra.exr"), names.end());
      EXPECT_NE(std::find(names.begin(), names.end(), "cost.exr"), names.end());
    }
    for (const std::string& name : names) {
      if (fs::path(name).extension() == ".png") {  // the same 8-bit picture, encoded the same way
        EXPECT_EQ(slurp(dir / "local_maps" / name), slurp(dir / "farm_maps" / name)) << name;
        continue;
      }
      auto a = read_image(dir / "local_maps" / name);
      auto b = read_image(dir / "farm_maps" / name);
      ASSERT_TRUE(a && b) << name;
      EXPECT_EQ(values_that_differ(*a, *b), 0u) << name;
    }
    auto a = read_image(dir / "local.exr");
    auto b = read_image(dir / "farm.exr");
    ASSERT_TRUE(a && b);
    EXPECT_EQ(values_that_differ(*a, *b), 0u);
  }
}

/// The stats JSON of a run.
nlohmann::json stats_of(const fs::path& file) { return nlohmann::json::parse(slurp(file), nullptr, false); }

/// How many records an -af file holds (0 when it does not parse).
std::size_t records_in(const fs::path& file) {
  const std::string bytes = slurp(file);
  auto contents = parse_cache_file_bytes({reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size()},
                                         file.filename().string());
  EXPECT_TRUE(contents) << contents.error().message;
  return contents ? contents->records.size() : 0;
}

// -af on the farm: a missing file is made from the job's records; given again it starts
// the job's cache, so the same frame makes no new records, and is saved again;
// rod render takes the farm's file as its own; a file made for other settings is refused
// with exit status 2 and left as it was.
TEST(FarmSystem, EmbeddedFarmLoadsExtendsAndSavesAnAmbientFile) {
  const fs::path dir = test_dir();
  write_text(dir / "small.rad", kSmallScene);
  const std::string args = "small.rad " + std::string(kSmallView) +
                           " -x 48 -y 48 --method ic -ab 1 -aa .2 -ad 64 -as 16 --spp 1 --tiles 8 -q";
  const CliRun cold = run_cli("farm " + args + " --workers 2 -o cold.exr -af farm.amb --stats cold.json", dir);
  ASSERT_EQ(cold.status, 0) << cold.err;
  ASSERT_TRUE(fs::exists(dir / "farm.amb"));
  const auto cold_stats = stats_of(dir / "cold.json");
  const auto cold_made = cold_stats["frames"][0]["records_made"].get<std::uint64_t>();
  const auto cold_kept = cold_stats["cache_records"].get<std::uint64_t>();
  ASSERT_GT(cold_made, 20u);
  // Every record the job kept went into the file (a duplicated tile's too: records_made
  // counts only the kept tiles').
  EXPECT_EQ(records_in(dir / "farm.amb"), cold_kept);
  EXPECT_GE(cold_kept, cold_made);

  const CliRun warm = run_cli("farm " + args + " --workers 2 -o warm.exr -af farm.amb --stats warm.json", dir);
  ASSERT_EQ(warm.status, 0) << warm.err;
  const auto warm_stats = stats_of(dir / "warm.json");
  const auto warm_made = warm_stats["frames"][0]["records_made"].get<std::uint64_t>();
  // Every lookup of the cold run succeeded against a part of this cache (at -ab 1 only
  // the primary hits look up), so none fails now.
  EXPECT_EQ(warm_made, 0u) << "cold " << cold_made;
  const auto warm_kept = warm_stats["cache_records"].get<std::uint64_t>();
  EXPECT_GE(warm_kept, cold_kept + warm_made);
  EXPECT_EQ(records_in(dir / "farm.amb"), warm_kept);

  // rod render reads the farm's file as one of its own (same scene, same settings).
  const CliRun local = run_cli("render " + args + " -o local.exr -af farm.amb --stats local.json", dir);
  ASSERT_EQ(local.status, 0) << local.err;
  EXPECT_EQ(stats_of(dir / "local.json")["frames"][0]["records_created"].get<std::uint64_t>(), 0u);

  const std::string before = slurp(dir / "farm.amb");
  const CliRun other = run_cli("farm " + args + " -ab 2 --workers 1 -o other.exr -af farm.amb", dir);
  EXPECT_EQ(other.status, 2) << other.err;
  EXPECT_NE(other.err.find("farm.amb"), std::string::npos) << other.err;
  EXPECT_EQ(slurp(dir / "farm.amb"), before);
  EXPECT_FALSE(fs::exists(dir / "other.exr"));
}

// --selective-aa reaches the workers: on and fallback let a farm's ic saliency frame
// reuse records farther from the pixels that get fewer rays and so make fewer, as rod
// render does; the frame's far_hits count fallback's farther lookups.
TEST(FarmSystem, EmbeddedFarmPassesSelectiveAaToItsWorkers) {
  const fs::path dir = test_dir();
  write_text(dir / "small.rad", kSmallScene);
  const std::string args = "small.rad " + std::string(kSmallView) +
                           " -x 48 -y 48 --method ic -ab 1 -ad 64 -as 16 --importance saliency --max-rpp 16"
                           " --tiles 8 --workers 1 --worker-threads 1 -q";
  std::map<std::string, std::uint64_t> made, far_hits;
  for (const std::string name : {"off", "fallback", "on"}) {
    const CliRun farm = run_cli("farm " + args + " --selective-aa " + name + " -o " + name + ".exr --stats " + name +
                                    ".json", dir);
    ASSERT_EQ(farm.status, 0) << farm.err;
    const auto frame = stats_of(dir / (name + ".json"))["frames"][0];
    made[name] = frame["records_made"].get<std::uint64_t>();
    far_hits[name] = frame["far_hits"].get<std::uint64_t>();
  }
  ASSERT_GT(made["off"], 20u);
  EXPECT_LT(made["on"], made["off"]);
  EXPECT_LT(made["fallback"], made["off"]);
  EXPECT_GT(far_hits["fallback"], 0u);
  EXPECT_EQ(far_hits["off"], 0u);
}

TEST(FarmSystem, SubmitRefusesBadInputWithExitStatus2) {
  const fs::path dir = test_dir();
  write_text(dir / "small.rad", kSmallScene);
  write_text(dir / "bad.rad", "void plastic grey 0 0 5 .5 .5\n");
  ServerProcess server(dir / "store", dir / "server", 0);
  CliRun r = run_cli("submit bad.rad -x 8 -y 8 -q --server " + server.address(), dir);
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("bad.rad:1"), std::string::npos) << r.err;
  r = run_cli("submit small.rad -x 8 -y 8 --cache sideways -q --server " + server.address(), dir);
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("--cache"), std::string::npos) << r.err;
  fs::create_directories(dir / "inner");
  r = run_cli("submit ../small.rad -x 8 -y 8 -q --server " + server.address(), dir / "inner");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("outside the working directory"), std::string::npos) << r.err;
  r = run_cli("watch j12345 --server " + server.address(), dir);
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("not found"), std::string::npos) << r.err;
}

// --peer-advertise: a malformed address, one with no peer service, and one off loopback
// without TLS (peers' records would cross the network in plain text) are each refused
// with exit status 2 and one line naming the option, before the worker connects.
TEST(FarmSystem, WorkerRefusesABadPeerAdvertiseWithExitStatus2) {
  const fs::path dir = test_dir();
  const struct {
    std::vector<std::string> args;
    std::string says;
  } cases[] = {
      {{"--peer-advertise", "::1"}, "--peer-advertise ::1: expected HOST:PORT"},
      {{"--peer-advertise", "host:0"}, "--peer-advertise host:0: expected HOST:PORT with a port in 1..65535"},
      {{"--peer-advertise", "[::1:80"}, "--peer-advertise [::1:80: expected HOST:PORT"},
      {{"--peer-listen", "", "--peer-advertise", "127.0.0.1:9000"}, "there is no peer service"},
      {{"--peer-advertise", "10.0.0.5:9000"}, "--peer-advertise 10.0.0.5:9000: not a loopback address"},
  };
  int k = 0;
  for (const auto& c : cases) {
    std::vector<std::string> argv = {ROD_WORKER_PATH, "--server", "127.0.0.1:1", "--give-up-seconds", "5"};
    argv.insert(argv.end(), c.args.begin(), c.args.end());
    const fs::path log = dir / fmt::format("worker{}", k++);
    Process worker(argv, log);
    EXPECT_EQ(worker.wait(), 2) << c.says;
    const std::string err = slurp(fs::path(log.string() + ".err"));
    EXPECT_NE(err.find(c.says), std::string::npos) << err;
    EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
  }
}

}  // namespace
}  // namespace rod::test
