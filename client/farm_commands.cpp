// `rod submit | watch | jobs | cancel | fetch` against a scheduler, and `rod farm`: an
// embedded scheduler (in this process, temporary store) with N local worker processes.
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <optional>
#include <thread>

#include <fmt/format.h>

#include "cli_support.h"
#include "commands.h"
#include "farm_client.h"
#include "rod/core/log.h"
#include "rod/image/image_io.h"
#include "rod/view/view_path.h"
#include "rpc/farm_server.h"
#include "scheduler/scheduler.h"
#include "store/job_store.h"

extern char** environ;

namespace rod::cli {
namespace {

namespace fs = std::filesystem;
namespace v1 = rod::v1;

/// The options shared by the commands that talk to a scheduler.
void add_server_options(CLI::App& app, farm::ChannelOptions& channel) {
  app.add_option("--server", channel.address, "scheduler address, host:port")->default_val("127.0.0.1:7878");
  app.add_option("--token", channel.token, "bearer token the scheduler requires");
  app.add_option("--tls-ca", channel.tls_ca, "PEM file of the CA of the scheduler's certificate (TLS)");
}

/// Parses a render's options plus the farm's; builds the job spec and its files.
struct ParsedJob {
  RenderOptions render;
  FarmOptions farm;
  RenderJob job;
  v1::JobSpec spec;
  std::vector<LocalFile> files;
  std::optional<CacheFileHeader> ambient_header;  ///< -af with --method ic
};

/// Writes each -o name of every frame from the fetched EXRs (any format rod render
/// writes), and the stats JSON.
Expected<void> write_outputs(const ParsedJob& p, const fs::path& results, bool quiet) {
  for (std::size_t k = 0; k < p.job.views.size(); ++k) {
    const int number = p.job.frame_numbers[k];
    auto image = read_image(results / fmt::format("frame_{:04d}.exr", number));
    if (!image) return unexpected(image.error());
    WriteOptions write = p.job.write;
    write.view_line = view_string(p.job.views[k]);
    write.attributes.emplace_back("Software", std::string("RoD ") + ROD_VERSION);
    for (const auto& o : p.render.outputs) {
      auto name = output_name(o, number);
      if (!name) return unexpected(name.error());
      if (auto ok = write_image(*image, *name, write); !ok) return ok;
      if (!quiet) std::fprintf(stderr, "rod: wrote %s\n", name->c_str());
    }
  }
  if (const std::string& maps = p.render.selective.maps_dir; !maps.empty()) {
    // map_estimate_0001.exr -> estimate.exr (one frame) or estimate_0001.exr, as rod render names them.
    std::error_code ec;
    fs::create_directories(maps, ec);
    if (ec) return fail(ErrorCode::io, "--maps " + maps + ": cannot create folder: " + ec.message());
    // One pass over the folder: each map's "_NNNN" names its frame.
    std::map<std::string, std::string> suffix_of;
    for (const int number : p.job.frame_numbers) {
      const std::string tag = fmt::format("_{:04d}", number);
      suffix_of[tag] = p.job.sequence ? tag : "";
    }
    for (const auto& entry : fs::directory_iterator(results, ec)) {
      const std::string stem = entry.path().stem().string();
      const auto tag_at = stem.rfind('_');
      if (stem.rfind("map_", 0) != 0 || tag_at == std::string::npos || tag_at <= 4) continue;
      const auto suffix = suffix_of.find(stem.substr(tag_at));
      if (suffix == suffix_of.end()) continue;
      const fs::path target =
          fs::path(maps) / (stem.substr(4, tag_at - 4) + suffix->second + entry.path().extension().string());
      fs::copy_file(entry.path(), target, fs::copy_options::overwrite_existing, ec);
      if (ec) return fail(ErrorCode::io, "--maps " + target.string() + ": " + ec.message());
    }
    if (ec) return fail(ErrorCode::io, results.string() + ": " + ec.message());
  }
  if (!p.render.stats_file.empty()) {
    std::error_code ec;
    fs::copy_file(results / "stats.json", p.render.stats_file, fs::copy_options::overwrite_existing, ec);
    if (ec) return fail(ErrorCode::io, "--stats " + p.render.stats_file + ": " + ec.message());
  }
  if (p.ambient_header) {
    // -af: the job's records (the file's own and every worker's) replace the file, as
    // rod render saves it: written beside it and renamed.
    const fs::path batch_file = results / "cache.rodb";
    std::ifstream in(batch_file, std::ios::binary);
    const std::vector<std::uint8_t> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    if (!in.good() && !in.eof()) return fail(ErrorCode::io, batch_file.string() + ": cannot read");
    auto records = deserialize_batch(bytes);
    if (!records) return fail(ErrorCode::internal, "the job's cache records: " + records.error().message);
    if (auto ok = save_cache_file(p.render.rp.af, *p.ambient_header, *records); !ok) return ok;
    if (!quiet) std::fprintf(stderr, "rod: wrote %s (%zu irradiance records)\n", p.render.rp.af.c_str(), records->size());
  }
  return {};
}

/// rod-worker beside this binary (installed), or in the build tree's worker folder.
fs::path worker_binary() {
  std::error_code ec;
  const fs::path self = fs::read_symlink("/proc/self/exe", ec);
  for (const fs::path& candidate : {self.parent_path() / "rod-worker", self.parent_path().parent_path() / "worker" / "rod-worker"})
    if (fs::exists(candidate, ec)) return candidate;
  return "rod-worker";
}

/// Local worker processes, stopped (TERM, then KILL) when it goes out of scope.
class WorkerProcesses {
 public:
  Expected<void> start(int count, int threads, int prefetch, int port, const fs::path& dir) {
    const fs::path binary = worker_binary();
    for (int k = 0; k < count; ++k) {
      std::vector<std::string> args = {binary.string(), "--server", fmt::format("127.0.0.1:{}", port),
                                       "--threads", std::to_string(threads), "--prefetch", std::to_string(prefetch),
                                       "--id", fmt::format("local-{}", k + 1),
                                       "--cache-dir", (dir / fmt::format("worker-{}", k + 1)).string(),
                                       "--give-up-seconds", "30", "-q"};
      std::vector<char*> argv;
      for (auto& a : args) argv.push_back(a.data());
      argv.push_back(nullptr);
      pid_t pid = 0;
      if (posix_spawnp(&pid, argv[0], nullptr, nullptr, argv.data(), environ) != 0)
        return fail(ErrorCode::io, binary.string() + ": cannot start a worker");
      m_pids.push_back(pid);
    }
    return {};
  }
  ~WorkerProcesses() { stop(); }
  /// SIGTERM (a worker first sends what its buffers hold), then SIGKILL after 5 s.
  void stop() {
    for (pid_t pid : m_pids) ::kill(pid, SIGTERM);
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(5);
    for (pid_t pid : m_pids) {
      int status = 0;
      while (::waitpid(pid, &status, WNOHANG) == 0) {
        if (std::chrono::steady_clock::now() > deadline) {
          ::kill(pid, SIGKILL);
          ::waitpid(pid, &status, 0);
          break;
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
      }
    }
    m_pids.clear();
  }
  /// True when a worker has already exited (it could not start or connect); it is reaped
  /// and forgotten, so that stop() sends no signal to a pid the system may reuse.
  bool any_exited() {
    const auto before = m_pids.size();
    std::erase_if(m_pids, [](pid_t pid) {
      int status = 0;
      return ::waitpid(pid, &status, WNOHANG) == pid;
    });
    return m_pids.size() != before;
  }

 private:
  std::vector<pid_t> m_pids;
};

std::optional<int> parse_job(const std::vector<std::string>& raw_args, CLI::App& app, ParsedJob& p,
                             bool output_required, Expected<void>& error) {
  auto remaining = take_rpict_options(raw_args, p.render.rp);
  if (!remaining) {
    error = unexpected(remaining.error());
    return std::nullopt;
  }
  add_render_options(app, p.render, output_required);
  p.farm.add_to(app, false);
  if (auto status = parse_options(app, *remaining)) return status;
  if (p.render.quiet) logger()->set_level(spdlog::level::err);
  auto job = make_render_job(p.render, app.count("--spp") > 0);
  if (!job) {
    error = unexpected(job.error());
    return std::nullopt;
  }
  p.job = std::move(*job);
  auto spec = make_job_spec(p.render, p.job, p.farm, p.files, p.ambient_header);
  if (!spec) {
    error = unexpected(spec.error());
    return std::nullopt;
  }
  p.spec = std::move(*spec);
  return std::nullopt;
}

}  // namespace

int run_submit(const std::vector<std::string>& args) {
  CLI::App app{"Submit a render to a RoD farm; prints the job id. Takes rod render's options.", "rod submit"};
  ParsedJob p;
  farm::ChannelOptions channel;
  add_server_options(app, channel);
  Expected<void> error;
  if (auto status = parse_job(args, app, p, false, error)) return *status;
  if (!error) return report(error.error());
  if (!p.render.outputs.empty())
    logger()->warn("-o: not used by submit (fetch the results with rod fetch JOB -o DIR)");
  if (p.ambient_header)
    logger()->warn("-af {}: read, not written back by submit (rod farm writes the job's records into it)",
                   p.render.rp.af);
  if (!p.render.selective.maps_dir.empty())
    logger()->warn("--maps {}: the maps come with rod fetch JOB -o DIR, as map_*_NNNN.exr/.png",
                   p.render.selective.maps_dir);
  auto client = FarmClient::connect(channel);
  if (!client) return report(client.error());
  auto uploaded = client->upload(p.files, p.spec);
  if (!uploaded) return report(uploaded.error());
  auto id = client->submit(p.spec);
  if (!id) return report(id.error());
  if (!p.render.quiet)
    std::fprintf(stderr, "rod: %d of %zu files uploaded; job %s has %d frame(s)\n", *uploaded, p.files.size(),
                 id->c_str(), p.spec.frames_size());
  std::printf("%s\n", id->c_str());
  return 0;
}

int run_watch(const std::vector<std::string>& args) {
  CLI::App app{"Follow a farm job to its end: a progress bar per frame.", "rod watch"};
  farm::ChannelOptions channel;
  std::string job_id;
  bool quiet = false;
  add_server_options(app, channel);
  app.add_option("job", job_id, "job id (from rod submit)")->required();
  app.add_flag("-q,--quiet", quiet, "print only the final state");
  if (auto status = parse_options(app, args)) return *status;
  auto client = FarmClient::connect(channel);
  if (!client) return report(client.error());
  auto last = client->watch(job_id, quiet);
  if (!last) return report(last.error());
  std::printf("%s %s%s%s\n", job_id.c_str(), state_name(last->state()).c_str(), last->error().empty() ? "" : ": ",
              last->error().c_str());
  return last->state() == v1::JOB_STATE_DONE ? 0 : 1;
}

int run_jobs(const std::vector<std::string>& args) {
  CLI::App app{"List a farm's jobs, newest first.", "rod jobs"};
  farm::ChannelOptions channel;
  std::uint32_t limit = 20;
  add_server_options(app, channel);
  app.add_option("--limit", limit, "at most this many")->default_val(20);
  if (auto status = parse_options(app, args)) return *status;
  auto client = FarmClient::connect(channel);
  if (!client) return report(client.error());
  auto jobs = client->list(limit);
  if (!jobs) return report(jobs.error());
  std::printf("%-8s %-10s %9s %13s %s\n", "JOB", "STATE", "FRAMES", "TILES", "NAME");
  for (const auto& j : *jobs)
    std::printf("%-8s %-10s %4u/%-4u %6llu/%-6llu %s\n", j.job_id().c_str(), state_name(j.state()).c_str(),
                j.frames_done(), j.frames(), (unsigned long long)j.tiles_done(), (unsigned long long)j.tiles(),
                j.name().c_str());
  return 0;
}

int run_cancel(const std::vector<std::string>& args) {
  CLI::App app{"Cancel a farm job; its workers are freed.", "rod cancel"};
  farm::ChannelOptions channel;
  std::string job_id;
  add_server_options(app, channel);
  app.add_option("job", job_id, "job id")->required();
  if (auto status = parse_options(app, args)) return *status;
  auto client = FarmClient::connect(channel);
  if (!client) return report(client.error());
  auto s = client->cancel(job_id);
  if (!s) return report(s.error());
  std::printf("%s %s\n", job_id.c_str(), state_name(s->state()).c_str());
  return 0;
}

int run_fetch(const std::vector<std::string>& args) {
  CLI::App app{"Fetch a farm job's results (EXR + PNG per finished frame, stats.json) into a folder.", "rod fetch"};
  farm::ChannelOptions channel;
  std::string job_id, dir;
  add_server_options(app, channel);
  app.add_option("job", job_id, "job id")->required();
  app.add_option("-o,--output", dir, "folder to write into")->required();
  if (auto status = parse_options(app, args)) return *status;
  auto client = FarmClient::connect(channel);
  if (!client) return report(client.error());
  auto files = client->fetch(job_id, dir);
  if (!files) return report(files.error());
  for (const auto& f : *files) std::printf("%s\n", f.c_str());
  return 0;
}

int run_farm(const std::vector<std::string>& args) {
  CLI::App app{"Render through an embedded farm: a scheduler in this process and N local worker processes. "
               "Takes rod render's options.",
               "rod farm"};
  ParsedJob p;
  int workers = 2, worker_threads = 0, worker_prefetch = 1;
  bool keep = false, verbose = false;
  app.add_option("--workers", workers, "local worker processes")->default_val(2)->check(CLI::Range(1, 256));
  app.add_option("--worker-threads", worker_threads, "threads per worker (0: the cores shared out)")
      ->default_val(0)->check(CLI::Range(0, 4096));
  app.add_option("--worker-prefetch", worker_prefetch, "leases each worker holds ready beyond the one it renders")
      ->default_val(1)->check(CLI::Range(0, 16));
  app.add_flag("--keep-store", keep, "keep the temporary store (its path is printed)");
  app.add_flag("-v,--verbose", verbose, "log the scheduler's events (jobs, workers, frames)");
  Expected<void> error;
  if (auto status = parse_job(args, app, p, true, error)) return *status;
  if (!error) return report(error.error());
  // The embedded scheduler logs through the same logger: its lifecycle lines only on -v.
  if (!verbose && !p.render.quiet) logger()->set_level(spdlog::level::warn);
  if (auto ok = check_outputs(p.render.outputs, p.job); !ok) return report(ok.error());

  const char* tmp = std::getenv("TMPDIR");
  std::string pattern = std::string(tmp && *tmp ? tmp : "/tmp") + "/rod-farm-XXXXXX";
  if (!::mkdtemp(pattern.data())) return report({ErrorCode::io, pattern + ": cannot create a temporary folder"});
  const fs::path dir = pattern;
  struct RemoveTemporary {  // after the scheduler and its store are closed (declared first)
    fs::path dir;
    bool keep;
    ~RemoveTemporary() {
      std::error_code ec;
      if (keep) std::fprintf(stderr, "rod: store kept in %s\n", dir.c_str());
      else fs::remove_all(dir, ec);
    }
  } remove_temporary{dir, keep};
  int status = 0;
  {
    auto store = server::JobStore::open(dir / "store");
    if (!store) return report(store.error());
    server::SchedulerOptions options;
    options.lease_seconds = 60;
    options.heartbeat_seconds = 2;
    auto scheduler = server::Scheduler::open(**store, options, dir / "store" / "work");
    if (!scheduler) return report(scheduler.error());
    server::ServerConfig config;
    config.address = "127.0.0.1:0";
    auto server = server::FarmServer::start(**scheduler, **store, config);
    if (!server) return report(server.error());
    const int cores = int(std::max(1u, std::thread::hardware_concurrency()));
    const int threads = worker_threads > 0 ? worker_threads : std::max(1, cores / workers);
    WorkerProcesses processes;
    if (auto ok = processes.start(workers, threads, worker_prefetch, (*server)->port(), dir); !ok) return report(ok.error());
    if (!p.render.quiet)
      std::fprintf(stderr, "rod: farm on 127.0.0.1:%d with %d worker(s) x %d thread(s)\n", (*server)->port(), workers,
                   threads);
    // The job goes in once every worker is there: a worker that connects later starts its
    // share of the first frame late (process start and scene load, 0.1-0.3 s here).
    const auto connect_deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    while ((*scheduler)->workers_connected() < std::size_t(workers)) {
      if (processes.any_exited() || std::chrono::steady_clock::now() > connect_deadline)
        return report({ErrorCode::io, fmt::format("rod farm: {} of {} local worker(s) connected; see rod-worker's "
                                                  "errors above", (*scheduler)->workers_connected(), workers)});
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    farm::ChannelOptions channel;
    channel.address = fmt::format("127.0.0.1:{}", (*server)->port());
    auto client = FarmClient::connect(channel);
    if (!client) return report(client.error());
    if (auto up = client->upload(p.files, p.spec); !up) return report(up.error());
    auto id = client->submit(p.spec);
    if (!id) return report(id.error());
    auto last = client->watch(*id, p.render.quiet);
    if (!last) return report(last.error());
    if (last->state() != v1::JOB_STATE_DONE) {
      std::fprintf(stderr, "rod: error: job %s %s: %s\n", id->c_str(), state_name(last->state()).c_str(),
                   last->error().c_str());
      status = 1;
    } else {
      // The workers stop first: the last records of their buffers reach the job's cache.
      processes.stop();
      auto fetched = client->fetch(*id, dir / "results", p.ambient_header.has_value());
      if (!fetched) return report(fetched.error());
      if (auto ok = write_outputs(p, dir / "results", p.render.quiet); !ok) return report(ok.error());
    }
  }
  return status;
}

}  // namespace rod::cli
