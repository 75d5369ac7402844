#include "worker_client.h"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <deque>
#include <map>
#include <mutex>
#include <set>
#include <thread>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "farm/sha256.h"
#include "rod/cache/record_io.h"
#include "rod/core/log.h"
#include "rod/v1/blob_service.grpc.pb.h"
#include "rod/v1/worker_service.grpc.pb.h"
#include "cache_peers.h"
#include "tile_renderer.h"

namespace rod::worker {
namespace {

namespace v1 = rod::v1;
using Clock = std::chrono::steady_clock;

std::string default_worker_id() {
  char host[256] = {};
  ::gethostname(host, sizeof host - 1);
  return fmt::format("{}:{}", host, ::getpid());
}

/// Fetches a blob from the scheduler into cache_dir/blobs (checked against its hash,
/// written beside and renamed, so a blob file that exists is whole).
class BlobCache {
 public:
  BlobCache(std::shared_ptr<grpc::Channel> channel, farm::ChannelOptions options, std::filesystem::path dir)
      : m_stub(v1::BlobService::NewStub(channel)), m_options(std::move(options)), m_dir(std::move(dir)) {}

  Expected<std::filesystem::path> file(const std::string& sha) {
    const auto path = m_dir / sha;
    std::error_code ec;
    if (std::filesystem::exists(path, ec)) return path;
    std::filesystem::create_directories(m_dir, ec);
    const auto part = m_dir / fmt::format(".{}.{}", sha, ::getpid());
    {
      std::unique_ptr<std::FILE, decltype(&std::fclose)> out(std::fopen(part.c_str(), "wb"), &std::fclose);
      if (!out) return fail(ErrorCode::io, part.string() + ": cannot write");
      grpc::ClientContext context;
      farm::prepare_call(context, m_options, std::chrono::minutes(10));
      v1::FetchBlobRequest request;
      request.set_sha256(sha);
      auto reader = m_stub->FetchBlob(&context, request);
      v1::FetchBlobResponse chunk;
      while (reader->Read(&chunk))
        if (std::fwrite(chunk.data().data(), 1, chunk.data().size(), out.get()) != chunk.data().size())
          return fail(ErrorCode::io, part.string() + ": write failed");
      const grpc::Status status = reader->Finish();
      if (!status.ok()) return unexpected(farm::from_status(status, "fetch blob " + sha));
    }
    auto got = farm::sha256_file(part);
    if (!got || *got != sha) {
      std::filesystem::remove(part, ec);
      return fail(ErrorCode::io, "blob " + sha + ": the bytes fetched do not match their hash");
    }
    std::filesystem::rename(part, path, ec);
    if (ec) return fail(ErrorCode::io, path.string() + ": " + ec.message());
    return path;
  }

 private:
  std::unique_ptr<v1::BlobService::Stub> m_stub;
  farm::ChannelOptions m_options;
  std::filesystem::path m_dir;
};

/// One connection: a reader thread fills the inbox; the caller's thread renders.
class Session {
 public:
  using Stream = grpc::ClientReaderWriter<v1::WorkerMessage, v1::SchedulerMessage>;

  Session(v1::WorkerService::Stub& stub, const farm::ChannelOptions& options) {
    // No deadline: the stream lives as long as the worker; heartbeats keep it honest.
    if (!options.token.empty()) m_context.AddMetadata("authorization", "Bearer " + options.token);
    m_stream = stub.Connect(&m_context);
  }

  /// `more_follows`: the caller writes again at once (a tile's result, then its next
  /// WorkRequest), so gRPC may hold this message and send both in one system call.
  bool write(const v1::WorkerMessage& m, bool more_follows = false) {
    std::lock_guard lock(m_write);
    grpc::WriteOptions options;
    if (more_follows) options.set_buffer_hint();
    m_held = more_follows;
    return m_stream->Write(m, options);
  }

  void start_reader() {
    m_reader = std::thread([this] {
      v1::SchedulerMessage m;
      while (m_stream->Read(&m)) {
        std::lock_guard lock(m_mutex);
        m_inbox.push_back(std::move(m));
        m_ready.notify_all();
      }
      std::lock_guard lock(m_mutex);
      m_broken = true;
      m_ready.notify_all();
    });
  }

  /// The next message, or nothing; with `wait`, waits for one until `stop`, a broken
  /// stream or `until`.
  std::optional<v1::SchedulerMessage> next(const std::atomic<bool>& stop, bool wait,
                                           std::chrono::steady_clock::time_point until =
                                               std::chrono::steady_clock::time_point::max()) {
    std::unique_lock lock(m_mutex);
    for (;;) {
      if (!m_inbox.empty()) {
        auto m = std::move(m_inbox.front());
        m_inbox.pop_front();
        return m;
      }
      if (m_broken || stop || !wait || std::chrono::steady_clock::now() >= until) return std::nullopt;
      m_ready.wait_for(lock, std::chrono::milliseconds(100));
    }
  }

  bool broken() {
    std::lock_guard lock(m_mutex);
    return m_broken;
  }

  /// The ids of leases received and not taken out of the inbox yet.
  std::vector<std::uint64_t> waiting_leases() {
    std::lock_guard lock(m_mutex);
    std::vector<std::uint64_t> ids;
    for (const auto& m : m_inbox)
      if (m.has_lease()) ids.push_back(m.lease().lease_id());
    return ids;
  }

  /// Ends the stream; when the scheduler ended it, its status says why.
  grpc::Status close() {
    if (!broken()) {
      // A message held by the buffer hint leaves now, before the cancel below can drop it
      // (a stop that came between a result and the request that was to follow it).
      bool held;
      {
        std::lock_guard lock(m_write);
        held = m_held;
      }
      if (held) {  // an empty heartbeat renews nothing
        v1::WorkerMessage flush;
        flush.mutable_heartbeat();
        write(flush);
      }
      m_stream->WritesDone();
      m_context.TryCancel();
    }
    if (m_reader.joinable()) m_reader.join();
    return m_stream->Finish();
  }

  ~Session() {
    if (m_reader.joinable()) {
      m_context.TryCancel();
      m_reader.join();
    }
  }

 private:
  grpc::ClientContext m_context;
  std::unique_ptr<Stream> m_stream;
  std::mutex m_write;
  bool m_held = false;  ///< the last write had the buffer hint (guarded by m_write)
  std::mutex m_mutex;
  std::condition_variable m_ready;
  std::deque<v1::SchedulerMessage> m_inbox;
  bool m_broken = false;
  std::thread m_reader;
};

struct JobExchange {
  std::vector<IrradianceRecord> buffer;  ///< own records not sent yet
  std::uint32_t threshold = 256;
  v1::CacheMode mode = v1::CACHE_MODE_NONE;
};

/// What a worker counts for its --stats file.
struct WorkerCounters {
  std::uint64_t tiles = 0, tiles_failed = 0;
  std::uint64_t records_made = 0;  ///< by every tile rendered, one taken back meanwhile too
  std::uint64_t batches_to_scheduler = 0, bytes_to_scheduler = 0;
  std::uint64_t batches_from_scheduler = 0, bytes_from_scheduler = 0, records_from_scheduler_new = 0;
  double seconds_rendering = 0;
};

void write_stats(const std::filesystem::path& file, const WorkerCounters& c, const CachePeers* peers) {
  if (file.empty()) return;
  nlohmann::json j = {{"tiles", c.tiles}, {"tiles_failed", c.tiles_failed}, {"records_made", c.records_made},
                      {"seconds_rendering", c.seconds_rendering},
                      {"scheduler", {{"batches_sent", c.batches_to_scheduler}, {"bytes_sent", c.bytes_to_scheduler},
                                     {"batches_received", c.batches_from_scheduler},
                                     {"bytes_received", c.bytes_from_scheduler},
                                     {"records_new", c.records_from_scheduler_new}}}};
  if (peers) {
    const PeerCounters& p = peers->counters();
    j["peers"] = {{"batches_sent", p.batches_sent.load()}, {"records_sent", p.records_sent.load()},
                  {"bytes_sent", p.bytes_sent.load()}, {"batches_received", p.batches_received.load()},
                  {"records_received", p.records_received.load()}, {"bytes_received", p.bytes_received.load()},
                  {"records_new", p.records_new.load()}, {"send_failures", p.send_failures.load()}};
  }
  if (std::FILE* f = std::fopen(file.c_str(), "w")) {
    const std::string text = j.dump(2) + "\n";
    std::fwrite(text.data(), 1, text.size(), f);
    std::fclose(f);
  }
}

}  // namespace

int run_worker(const WorkerConfig& config, const std::atomic<bool>& stop) {
  const std::string wanted_id = config.worker_id.empty() ? default_worker_id() : config.worker_id;
  auto channel = farm::make_channel(config.scheduler);
  if (!channel) {
    std::fprintf(stderr, "rod-worker: error: %s\n", channel.error().message.c_str());
    return exit_status(channel.error());
  }
  auto stub = v1::WorkerService::NewStub(*channel);
  BlobCache blobs(*channel, config.scheduler, config.cache_dir / "blobs");
  TileRenderer renderer(config.cache_dir, config.threads,
                        [&blobs](const std::string& sha) { return blobs.file(sha); });
  std::map<std::string, JobExchange> exchanges;
  WorkerCounters counted;
  std::unique_ptr<CachePeers> peers;
  if (!config.peer_listen.empty()) {
    auto started = CachePeers::start(
        config.peer_listen, config.scheduler.token, wanted_id,
        [&renderer](const std::string& job, std::vector<IrradianceRecord> records) {
          return renderer.merge(job, records);
        },
        {config.peer_tls_cert, config.peer_tls_key, config.peer_tls_ca});
    if (!started) {
      std::fprintf(stderr, "rod-worker: error: %s\n", started.error().message.c_str());
      return exit_status(started.error());
    }
    peers = std::move(*started);
  }
  struct StatsAtExit {
    const std::filesystem::path& file;
    const WorkerCounters& counted;
    const std::unique_ptr<CachePeers>& peers;
    ~StatsAtExit() { write_stats(file, counted, peers.get()); }
  } stats_at_exit{config.stats_file, counted, peers};
  std::uint64_t tiles_done = 0;
  double backoff = 0.25;
  auto unreachable_since = Clock::now();

  while (!stop) {
    Session session(*stub, config.scheduler);
    v1::WorkerMessage hello;
    hello.mutable_hello()->set_worker_id(wanted_id);
    hello.mutable_hello()->set_cores(std::uint32_t(config.threads > 0 ? config.threads
                                                                      : int(std::thread::hardware_concurrency())));
    hello.mutable_hello()->set_version(ROD_VERSION);
    hello.mutable_hello()->set_protocol(farm::kFarmProtocol);
    if (peers)
      hello.mutable_hello()->set_peer_address(config.peer_advertise.empty() ? peers->address() : config.peer_advertise);
    session.start_reader();
    std::optional<v1::SchedulerMessage> welcome;
    if (session.write(hello)) welcome = session.next(stop, true);
    if (!welcome || !welcome->has_welcome()) {
      const grpc::Status status = session.close();
      if (status.error_code() == grpc::StatusCode::UNAUTHENTICATED ||
          status.error_code() == grpc::StatusCode::FAILED_PRECONDITION) {
        std::fprintf(stderr, "rod-worker: error: %s\n", farm::from_status(status, "connect").message.c_str());
        return 2;
      }
      if (config.give_up_seconds > 0 &&
          std::chrono::duration<double>(Clock::now() - unreachable_since).count() > config.give_up_seconds) {
        std::fprintf(stderr, "rod-worker: scheduler %s unreachable for %.0f s; giving up\n",
                     config.scheduler.address.c_str(), config.give_up_seconds);
        return 1;
      }
      logger()->warn("scheduler {} not reachable ({}); retrying in {:.2f} s", config.scheduler.address,
                     status.error_message(), backoff);
      for (double waited = 0; waited < backoff && !stop; waited += 0.05)
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
      backoff = std::min(backoff * 2, config.max_backoff_seconds);
      continue;
    }
    backoff = 0.25;
    const std::string id = welcome->welcome().worker_id();
    const double heartbeat_s = std::max(0.05, welcome->welcome().heartbeat_seconds());
    logger()->info("worker {} connected to {}", id, config.scheduler.address);

    // Heartbeats renew the lease in hand from their own thread (a tile may take longer
    // than a lease).
    std::mutex lease_mutex;
    std::set<std::uint64_t> held;
    std::atomic<bool> session_over{false};
    std::thread heartbeat([&] {
      auto next = Clock::now();
      while (!session_over && !stop) {
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
        if (Clock::now() < next) continue;
        next = Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(heartbeat_s));
        v1::WorkerMessage m;
        m.mutable_heartbeat();  // a heartbeat with no lease is still a heartbeat
        {
          std::lock_guard lock(lease_mutex);
          for (auto l : held) m.mutable_heartbeat()->add_lease_ids(l);
        }
        // The leases waiting in the inbox (prefetched) are held too.
        for (auto l : session.waiting_leases()) m.mutable_heartbeat()->add_lease_ids(l);
        if (!session.write(m)) break;
      }
    });

    // Sends a job's buffered records (if any): to the scheduler, and in distributed mode to
    // every peer (from the sender thread); the scheduler keeps the job's cache for late
    // joiners, later frames and -af.
    auto share = [&](const std::string& job_id, JobExchange& x) -> bool {
      if (x.buffer.empty()) return true;
      const auto bytes = serialize_batch(x.buffer);
      std::string batch_bytes(bytes.begin(), bytes.end());
      if (x.mode == v1::CACHE_MODE_DISTRIBUTED && peers)
        peers->broadcast(job_id, batch_bytes, std::uint32_t(x.buffer.size()));
      v1::WorkerMessage batch;
      batch.mutable_records()->set_job_id(job_id);
      batch.mutable_records()->set_count(std::uint32_t(x.buffer.size()));
      batch.mutable_records()->set_records(std::move(batch_bytes));
      ++counted.batches_to_scheduler;
      counted.bytes_to_scheduler += batch.records().records().size();
      x.buffer.clear();
      return session.write(batch);
    };
    std::set<std::string> session_jobs;  ///< jobs this scheduler told this session about
    auto share_all = [&]() -> bool {
      for (const std::string& job_id : session_jobs) {
        auto x = exchanges.find(job_id);
        if (x != exchanges.end() && x->second.mode != v1::CACHE_MODE_NONE && !share(job_id, x->second)) return false;
      }
      return true;
    };
    // Batches of a job's cache that leases introducing the job said follow them, not yet
    // merged: a lease of the job waits for them before it renders (TileLease.records_follow).
    std::map<std::string, std::uint32_t> records_due;
    auto note_lease = [&](const v1::SchedulerMessage& m) {
      if (m.has_lease() && m.lease().has_job() && m.lease().records_follow() > 0)
        records_due[m.lease().job_id()] += m.lease().records_follow();
    };
    auto merge_from_scheduler = [&](const v1::CacheBatch& batch) {
      if (auto due = records_due.find(batch.job_id()); due != records_due.end() && due->second > 0) --due->second;
      const std::string& bytes = batch.records();
      auto records = deserialize_batch({reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size()});
      if (!records) {
        logger()->warn("cache batch from the scheduler refused: {}", records.error().message);
        return;
      }
      ++counted.batches_from_scheduler;
      counted.bytes_from_scheduler += bytes.size();
      counted.records_from_scheduler_new += renderer.merge(batch.job_id(), *records);
    };
    // A job's scene and cache, and how it shares records (before its first tile).
    auto prepare = [&](const v1::JobForWorker& job) -> Expected<void> {
      session_jobs.insert(job.job_id());
      if (peers && farm::effective_cache_mode(job.spec()) == v1::CACHE_MODE_DISTRIBUTED)
        peers->set_peers(job.job_id(), std::vector<std::string>(job.peers().begin(), job.peers().end()));
      if (renderer.has_job(job.job_id())) return {};
      // Leases already waiting are renewed while the scene loads (it may take a while).
      for (std::uint64_t id : session.waiting_leases()) {
        std::lock_guard lock(lease_mutex);
        held.insert(id);
      }
      const auto loading = Clock::now();
      auto added = renderer.add_job(job);
      if (!added) {
        logger()->warn("job {}: cannot load it: {}", job.job_id(), added.error().message);
        return added;
      }
      logger()->info("job {}: scene loaded in {:.3f} s", job.job_id(),
                     std::chrono::duration<double>(Clock::now() - loading).count());
      renderer.trim(4);
      JobExchange& x = exchanges[job.job_id()];
      x.mode = job.spec().settings().method() == v1::METHOD_IC ? farm::effective_cache_mode(job.spec())
                                                               : v1::CACHE_MODE_NONE;
      x.threshold = job.spec().ic_buffer() == 0 ? 256 : job.spec().ic_buffer();
      return {};
    };
    std::set<std::uint64_t> cancelled;
    std::deque<v1::SchedulerMessage> later;
    bool asked = false;
    bool first_ask = true;  // the slot to render in, and the ones held ready
    bool ok = true;
    while (!stop && ok) {
      if (!asked) {
        v1::WorkerMessage m;
        m.mutable_request()->set_slots(first_ask ? 1 + std::uint32_t(std::max(0, config.prefetch)) : 1);
        ok = session.write(m);
        asked = true;
        first_ask = false;
      }
      std::optional<v1::SchedulerMessage> message;
      if (!later.empty()) {
        message = std::move(later.front());
        later.pop_front();
      } else {
        message = session.next(stop, true);
        if (message) note_lease(*message);
      }
      if (!message) break;
      if (message->has_records()) {
        merge_from_scheduler(message->records());
        continue;
      }
      if (message->has_peers()) {
        if (peers)
          peers->set_peers(message->peers().job_id(),
                           std::vector<std::string>(message->peers().peers().begin(), message->peers().peers().end()));
        continue;
      }
      if (message->has_cancel()) {
        cancelled.insert(message->cancel().lease_id());
        continue;
      }
      if (message->has_prepare()) {
        prepare(message->prepare());
        continue;
      }
      if (message->has_flush()) {  // idle: nothing may wait for a next tile
        ok = share_all();
        continue;
      }
      if (!message->has_lease()) continue;
      const v1::TileLease& lease = message->lease();
      asked = false;
      session_jobs.insert(lease.job_id());
      {
        std::lock_guard lock(lease_mutex);
        held.insert(lease.lease_id());
      }
      Expected<TileOutput> output = TileOutput{};
      if (lease.has_job() && !renderer.has_job(lease.job_id()))
        if (auto added = prepare(lease.job()); !added) output = unexpected(added.error());
      // Records, cancels and flushes that came while a lease was on its way or rendered;
      // first waiting for the job's batches that a lease said follow it (records_due), up
      // to the lease's deadline: past it the tile is rendered with what has come.
      bool flush_requested = false;
      const auto wait_until = std::chrono::steady_clock::now() +
                              std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                  std::chrono::duration<double>(std::clamp(lease.deadline_seconds(), 1.0, 3600.0)));
      auto drain = [&](bool wait_for_records) {
        const auto due = [&] {
          auto it = records_due.find(lease.job_id());
          return wait_for_records && it != records_due.end() && it->second > 0;
        };
        while (auto early = session.next(stop, due(), wait_until)) {
          note_lease(*early);
          if (early->has_records()) merge_from_scheduler(early->records());
          else if (early->has_cancel()) cancelled.insert(early->cancel().lease_id());
          else if (early->has_flush()) flush_requested = true;
          else {  // handled after this tile; a lease among them is renewed meanwhile
            if (early->has_lease()) {
              std::lock_guard lock(lease_mutex);
              held.insert(early->lease().lease_id());
            }
            later.push_back(std::move(*early));
          }
        }
        if (due() && !stop && !session.broken()) {
          logger()->warn("lease {}: {} cache batch(es) of job {} had not come by the lease's deadline; "
                         "rendering without them", lease.lease_id(), records_due[lease.job_id()], lease.job_id());
          records_due.erase(lease.job_id());
        }
      };
      drain(true);
      bool unknown = false;
      // A tile that ends without a result still answers a FlushRecords that came with it.
      auto flush_if_asked = [&] {
        if (flush_requested) ok = share_all() && ok;
      };
      if (cancelled.count(lease.lease_id())) {  // taken back before it began: not rendered
        std::lock_guard lock(lease_mutex);
        held.erase(lease.lease_id());
        flush_if_asked();
        continue;
      }
      if (renderer.has_job(lease.job_id())) {
        output = renderer.render(lease);
        drain(false);  // a FlushRecords sent while this tile rendered goes before its result
      } else if (output && !lease.has_job()) {
        output = fail(ErrorCode::internal, "job " + lease.job_id() + " is unknown to this worker");
        unknown = true;
      }
      {
        std::lock_guard lock(lease_mutex);
        held.erase(lease.lease_id());
      }
      // A tile's records are in this worker's cache, and its later tiles use them: they
      // go to the job's cache even when the lease was taken back while the tile rendered
      // (its duplicate finished first). Dropped, a later tile's lookups that they served
      // would fail against the job's cache, and a warm frame would make them again.
      // They count as made here too, so the worker's stats agree with the job's cache.
      if (output) {
        counted.records_made += output->records.size();
        counted.seconds_rendering += output->stats.seconds;
      }
      if (auto shared = exchanges.find(lease.job_id());
          output && shared != exchanges.end() && shared->second.mode != v1::CACHE_MODE_NONE)
        shared->second.buffer.insert(shared->second.buffer.end(), output->records.begin(), output->records.end());
      if (cancelled.count(lease.lease_id())) {
        flush_if_asked();
        continue;
      }
      v1::WorkerMessage reply;
      if (!output && !unknown) ++counted.tiles_failed;
      if (!output) {
        reply.mutable_failure()->set_lease_id(lease.lease_id());
        reply.mutable_failure()->set_reason(output.error().message);
        reply.mutable_failure()->set_job_unknown(unknown);
        logger()->warn("lease {} failed: {}", lease.lease_id(), output.error().message);
        flush_if_asked();
        ok = session.write(reply) && ok;
        continue;
      }
      v1::TileResult* r = reply.mutable_result();
      r->set_lease_id(lease.lease_id());
      r->set_rgb(std::move(output->rgb));
      r->set_variance(std::move(output->variance));
      r->set_cost(std::move(output->cost));
      r->set_seconds(output->stats.seconds);
      r->set_rays(std::uint64_t(output->stats.rays.total()));
      r->set_samples(std::uint64_t(output->stats.samples));
      r->set_records_made(output->records.size());
      r->set_cache_lookups(std::uint64_t(output->stats.ic.lookups));
      r->set_cache_far_hits(std::uint64_t(output->stats.ic.far_hits));
      // Records first (in the buffer above): the scheduler stores them before the tile
      // counts as done.
      JobExchange& x = exchanges[lease.job_id()];
      if (x.mode != v1::CACHE_MODE_NONE) {
        if (flush_requested) ok = share_all();
        else if (x.buffer.size() >= x.threshold || lease.flush_records()) ok = share(lease.job_id(), x);
      } else if (flush_requested) {
        ok = share_all();
      }
      // The next WorkRequest follows at the top of the loop, unless the worker stops here.
      const bool request_follows = !stop && !(config.max_tiles > 0 && tiles_done + 1 >= config.max_tiles);
      ok = ok && session.write(reply, request_follows);
      ++tiles_done;
      ++counted.tiles;
      if (config.max_tiles > 0 && tiles_done >= config.max_tiles) {
        session_over = true;
        heartbeat.join();
        session.close();
        return 0;
      }
    }
    // Stopped (SIGTERM, rod farm's end): what the buffers hold goes to the scheduler first.
    if (stop && ok) share_all();
    session_over = true;
    heartbeat.join();
    const grpc::Status status = session.close();
    if (stop) break;
    unreachable_since = Clock::now();
    logger()->warn("stream to {} ended ({}); reconnecting", config.scheduler.address, status.error_message());
  }
  return 0;
}

}  // namespace rod::worker
