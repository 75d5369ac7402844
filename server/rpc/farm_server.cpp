#include "rpc/farm_server.h"

#include <unistd.h>

#include <atomic>
#include <cstdio>
#include <fstream>
#include <thread>

#include <fmt/format.h>
#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/grpcpp.h>
#include <grpcpp/health_check_service_interface.h>

#include "farm/grpc_support.h"
#include "farm/sha256.h"
#include "rod/core/log.h"
#include "rod/v1/blob_service.grpc.pb.h"
#include "rod/v1/render_service.grpc.pb.h"
#include "rod/v1/worker_service.grpc.pb.h"

namespace rod::server {
namespace {

namespace v1 = rod::v1;
constexpr std::size_t kChunkBytes = 1 << 20;
constexpr int kMaxHashesPerCall = 10'000;

grpc::Status status_of(const Error& e) { return farm::to_status(e); }

/// Streams a file (or bytes) in chunks through `write(offset, data, size, last)`.
template <typename Write>
grpc::Status stream_file(const std::filesystem::path& path, Write&& write) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return {grpc::StatusCode::NOT_FOUND, path.filename().string() + ": not in the store"};
  std::error_code ec;
  const std::uint64_t size = std::filesystem::file_size(path, ec);
  std::string chunk(kChunkBytes, '\0');
  std::uint64_t offset = 0;
  do {
    in.read(chunk.data(), std::streamsize(chunk.size()));
    const std::size_t n = std::size_t(in.gcount());
    if (!write(offset, chunk.substr(0, n), size, offset + n >= size)) return {grpc::StatusCode::CANCELLED, "client gone"};
    offset += n;
  } while (offset < size && in);
  if (offset != size) return {grpc::StatusCode::DATA_LOSS, path.filename().string() + ": short read"};
  return grpc::Status::OK;
}

class BlobServiceImpl final : public v1::BlobService::Service {
 public:
  BlobServiceImpl(JobStore& store, const ServerConfig& config, std::filesystem::path temp_dir)
      : m_store(store), m_config(config), m_temp(std::move(temp_dir)) {}

  grpc::Status HasBlobs(grpc::ServerContext* context, const v1::HasBlobsRequest* request,
                        v1::HasBlobsResponse* response) override {
    if (auto s = farm::check_token(*context, m_config.token); !s.ok()) return s;
    if (request->sha256_size() > kMaxHashesPerCall)
      return {grpc::StatusCode::RESOURCE_EXHAUSTED, fmt::format("sha256: {} hashes, the limit is {}",
                                                                request->sha256_size(), kMaxHashesPerCall)};
    for (int k = 0; k < request->sha256_size(); ++k) {
      if (!farm::valid_sha256(request->sha256(k)))
        return {grpc::StatusCode::INVALID_ARGUMENT, fmt::format("sha256[{}]: not 64 lower-case hex digits", k)};
      if (!m_store.has_blob(request->sha256(k))) response->add_missing(request->sha256(k));
    }
    return grpc::Status::OK;
  }

  grpc::Status UploadBlobs(grpc::ServerContext* context, grpc::ServerReader<v1::UploadBlobsRequest>* reader,
                           v1::UploadBlobsResponse* response) override {
    if (auto s = farm::check_token(*context, m_config.token); !s.ok()) return s;
    static std::atomic<int> counter{0};
    const auto temp = m_temp / fmt::format("upload-{}-{}", ::getpid(), counter++);
    std::string current;
    std::uint64_t offset = 0;
    std::unique_ptr<std::FILE, decltype(&std::fclose)> file(nullptr, &std::fclose);
    auto cleanup = [&] {
      file.reset();
      std::error_code ec;
      std::filesystem::remove(temp, ec);
    };
    v1::UploadBlobsRequest chunk;
    while (reader->Read(&chunk)) {
      if (current.empty()) {
        if (!farm::valid_sha256(chunk.sha256())) {
          cleanup();
          return {grpc::StatusCode::INVALID_ARGUMENT, "sha256: not 64 lower-case hex digits"};
        }
        current = chunk.sha256();
        offset = 0;
        file.reset(std::fopen(temp.c_str(), "wb"));
        if (!file) return {grpc::StatusCode::UNAVAILABLE, "cannot write to the blob store"};
      }
      if (chunk.sha256() != current || chunk.offset() != offset) {
        cleanup();
        return {grpc::StatusCode::INVALID_ARGUMENT,
                fmt::format("blob {}: chunk at offset {} out of order (expected {} of {})", chunk.sha256(),
                            chunk.offset(), offset, current)};
      }
      if (offset + chunk.data().size() > m_config.max_blob_bytes) {
        cleanup();
        return {grpc::StatusCode::RESOURCE_EXHAUSTED,
                fmt::format("blob {}: over the limit of {} bytes", current, m_config.max_blob_bytes)};
      }
      if (std::fwrite(chunk.data().data(), 1, chunk.data().size(), file.get()) != chunk.data().size()) {
        cleanup();
        return {grpc::StatusCode::UNAVAILABLE, "blob store: write failed (disk full?)"};
      }
      offset += chunk.data().size();
      if (!chunk.last()) continue;
      file.reset();
      auto sha = farm::sha256_file(temp);
      if (!sha || *sha != current) {
        cleanup();
        return {grpc::StatusCode::INVALID_ARGUMENT,
                fmt::format("blob {}: its {} bytes hash to {}", current, offset, sha ? *sha : "?")};
      }
      auto stored = m_store.adopt_blob(current, temp);
      cleanup();
      if (!stored) return status_of(stored.error());
      if (*stored) response->set_stored(response->stored() + 1);
      else response->set_already_had(response->already_had() + 1);
      current.clear();
    }
    if (!current.empty()) {
      cleanup();
      return {grpc::StatusCode::INVALID_ARGUMENT, "blob " + current + ": stream ended before its last chunk"};
    }
    return grpc::Status::OK;
  }

  grpc::Status FetchBlob(grpc::ServerContext* context, const v1::FetchBlobRequest* request,
                         grpc::ServerWriter<v1::FetchBlobResponse>* writer) override {
    if (auto s = farm::check_token(*context, m_config.token); !s.ok()) return s;
    if (!farm::valid_sha256(request->sha256()))
      return {grpc::StatusCode::INVALID_ARGUMENT, "sha256: not 64 lower-case hex digits"};
    if (!m_store.has_blob(request->sha256()))
      return {grpc::StatusCode::NOT_FOUND, "blob " + request->sha256() + " not found"};
    return stream_file(m_store.blob_path(request->sha256()),
                       [&](std::uint64_t offset, std::string data, std::uint64_t size, bool) {
                         v1::FetchBlobResponse r;
                         r.set_offset(offset);
                         r.set_data(std::move(data));
                         r.set_size(size);
                         return writer->Write(r);
                       });
  }

 private:
  JobStore& m_store;
  const ServerConfig& m_config;
  std::filesystem::path m_temp;
};

class RenderServiceImpl final : public v1::RenderService::Service {
 public:
  RenderServiceImpl(Scheduler& scheduler, const ServerConfig& config) : m_scheduler(scheduler), m_config(config) {}

  grpc::Status SubmitJob(grpc::ServerContext* context, const v1::SubmitJobRequest* request,
                         v1::SubmitJobResponse* response) override {
    if (auto s = farm::check_token(*context, m_config.token); !s.ok()) return s;
    auto id = m_scheduler.submit(request->spec());
    if (!id) return status_of(id.error());
    response->set_job_id(*id);
    return grpc::Status::OK;
  }

  grpc::Status WatchJob(grpc::ServerContext* context, const v1::WatchJobRequest* request,
                        grpc::ServerWriter<v1::JobEvent>* writer) override {
    if (auto s = farm::check_token(*context, m_config.token); !s.ok()) return s;
    auto queue = m_scheduler.watch(request->job_id(), request->previews());
    if (!queue) return status_of(queue.error());
    const std::shared_ptr<JobEventQueue>& q = *queue;
    for (;;) {
      std::deque<v1::JobEvent> events;
      bool done = false;
      {
        std::unique_lock lock(q->mutex);
        q->ready.wait_for(lock, std::chrono::milliseconds(250), [&] { return q->done || !q->events.empty(); });
        events.swap(q->events);
        done = q->done;
      }
      for (const auto& e : events)
        if (!writer->Write(e)) {
          m_scheduler.unwatch(request->job_id(), q);
          return {grpc::StatusCode::CANCELLED, "watcher gone"};
        }
      if (done) return grpc::Status::OK;
      if (context->IsCancelled()) {
        m_scheduler.unwatch(request->job_id(), q);
        return {grpc::StatusCode::CANCELLED, "watcher gone"};
      }
    }
  }

  grpc::Status GetJob(grpc::ServerContext* context, const v1::GetJobRequest* request,
                      v1::GetJobResponse* response) override {
    if (auto s = farm::check_token(*context, m_config.token); !s.ok()) return s;
    auto status = m_scheduler.status(request->job_id());
    if (!status) return status_of(status.error());
    *response->mutable_status() = *status;
    if (auto spec = m_scheduler.spec(request->job_id())) *response->mutable_spec() = *spec;
    return grpc::Status::OK;
  }

  grpc::Status ListJobs(grpc::ServerContext* context, const v1::ListJobsRequest* request,
                        v1::ListJobsResponse* response) override {
    if (auto s = farm::check_token(*context, m_config.token); !s.ok()) return s;
    for (auto& j : m_scheduler.list(std::min<std::uint32_t>(request->limit(), 10'000)))
      *response->add_jobs() = std::move(j);
    return grpc::Status::OK;
  }

  grpc::Status CancelJob(grpc::ServerContext* context, const v1::CancelJobRequest* request,
                         v1::CancelJobResponse* response) override {
    if (auto s = farm::check_token(*context, m_config.token); !s.ok()) return s;
    auto status = m_scheduler.cancel(request->job_id());
    if (!status) {
      if (status.error().code == ErrorCode::invalid_input)
        return {grpc::StatusCode::FAILED_PRECONDITION, status.error().message};
      return status_of(status.error());
    }
    *response->mutable_status() = *status;
    return grpc::Status::OK;
  }

  grpc::Status FetchResult(grpc::ServerContext* context, const v1::FetchResultRequest* request,
                           grpc::ServerWriter<v1::FetchResultResponse>* writer) override {
    if (auto s = farm::check_token(*context, m_config.token); !s.ok()) return s;
    std::optional<int> frame;
    if (request->has_frame_index()) frame = int(std::min<std::uint32_t>(request->frame_index(), 1u << 30));
    auto files = m_scheduler.results(request->job_id(), frame, request->cache_records());
    if (!files) return status_of(files.error());
    for (const ResultFile& f : *files) {
      auto write = [&](std::uint64_t offset, std::string data, std::uint64_t size, bool last) {
        v1::FetchResultResponse r;
        r.set_file_name(f.name);
        r.set_offset(offset);
        r.set_data(std::move(data));
        r.set_size(size);
        r.set_last(last);
        return writer->Write(r);
      };
      grpc::Status s;
      if (f.path.empty()) {
        // In chunks, as files are: the cache's records may be many megabytes.
        std::size_t offset = 0;
        do {
          const std::size_t n = std::min(kChunkBytes, f.bytes.size() - offset);
          const auto* at = reinterpret_cast<const char*>(f.bytes.data()) + offset;
          if (!write(offset, std::string(at, n), f.bytes.size(), offset + n == f.bytes.size())) {
            s = grpc::Status(grpc::StatusCode::CANCELLED, "client gone");
            break;
          }
          offset += n;
        } while (offset < f.bytes.size());
      } else {
        s = stream_file(f.path, write);
      }
      if (!s.ok()) return s;
    }
    return grpc::Status::OK;
  }

 private:
  Scheduler& m_scheduler;
  const ServerConfig& m_config;
};

/// One worker's stream. Messages the handler's own thread causes (the lease that answers
/// this worker's request) are written by that thread after each message it handles;
/// messages other threads cause (a lease freed by another worker's result, a cancel, a
/// cache batch) wake a writer thread, so that the scheduler never blocks on this worker's
/// network and a request costs no extra thread switch.
class WorkerConnection {
 public:
  explicit WorkerConnection(grpc::ServerReaderWriter<v1::SchedulerMessage, v1::WorkerMessage>* stream,
                            grpc::ServerContext* context)
      : m_stream(stream), m_context(context), m_handler(std::this_thread::get_id()) {
    m_writer = std::thread([this] { write_loop(); });
  }
  ~WorkerConnection() { close(); }
  /// Stops the writer and refuses later messages; from the handler's thread before it
  /// returns (gRPC frees the stream then), so no thread writes to it afterwards.
  void close() {
    {
      std::lock_guard lock(m_mutex);
      m_closed = true;
    }
    m_ready.notify_all();
    if (m_writer.joinable() && std::this_thread::get_id() != m_writer.get_id()) m_writer.join();
    std::lock_guard write(m_write);  // a write begun by another thread's flush has ended
  }
  void push(v1::SchedulerMessage&& m) {
    {
      std::lock_guard lock(m_mutex);
      if (m_closed) return;
      m_queue.push_back(std::move(m));
    }
    if (std::this_thread::get_id() != m_handler) m_ready.notify_one();
  }
  /// Called by the handler's thread after each message: writes what is queued.
  void flush() { write_queued(); }

 private:
  /// Writes the queue (all but the last message with a buffer hint, so that a burst goes
  /// out in few packets); false once the stream is broken.
  bool write_queued() {
    std::lock_guard write(m_write);
    std::deque<v1::SchedulerMessage> batch;
    {
      std::lock_guard lock(m_mutex);
      if (m_closed) return false;
      batch.swap(m_queue);
    }
    for (std::size_t k = 0; k < batch.size(); ++k) {
      grpc::WriteOptions options;
      if (k + 1 < batch.size()) options.set_buffer_hint();
      if (!m_stream->Write(batch[k], options)) {
        m_context->TryCancel();  // the reader's Read fails too, and the handler ends
        std::lock_guard lock(m_mutex);
        m_closed = true;
        return false;
      }
    }
    return true;
  }

  void write_loop() {
    for (;;) {
      {
        std::unique_lock lock(m_mutex);
        m_ready.wait(lock, [&] { return m_closed || !m_queue.empty(); });
        if (m_queue.empty()) return;
      }
      if (!write_queued()) return;
    }
  }

  grpc::ServerReaderWriter<v1::SchedulerMessage, v1::WorkerMessage>* m_stream;
  grpc::ServerContext* m_context;
  std::thread::id m_handler;
  std::mutex m_mutex;  ///< the queue
  std::mutex m_write;  ///< one writer at a time on the stream
  std::condition_variable m_ready;
  std::deque<v1::SchedulerMessage> m_queue;
  bool m_closed = false;
  std::thread m_writer;
};

class WorkerServiceImpl final : public v1::WorkerService::Service {
 public:
  WorkerServiceImpl(Scheduler& scheduler, const ServerConfig& config) : m_scheduler(scheduler), m_config(config) {}

  grpc::Status Connect(grpc::ServerContext* context,
                       grpc::ServerReaderWriter<v1::SchedulerMessage, v1::WorkerMessage>* stream) override {
    if (auto s = farm::check_token(*context, m_config.token); !s.ok()) return s;
    v1::WorkerMessage message;
    if (!stream->Read(&message)) return {grpc::StatusCode::CANCELLED, "worker left before its hello"};
    if (!message.has_hello()) return {grpc::StatusCode::INVALID_ARGUMENT, "the first message must be a hello"};
    if (message.hello().version() != ROD_VERSION)
      return {grpc::StatusCode::FAILED_PRECONDITION,
              fmt::format("worker version {} differs from the scheduler's {}", message.hello().version(), ROD_VERSION)};
    if (message.hello().protocol() < farm::kFarmProtocol)
      return {grpc::StatusCode::FAILED_PRECONDITION,
              fmt::format("worker speaks farm protocol {}; this scheduler needs {} (update rod-worker)",
                          message.hello().protocol(), farm::kFarmProtocol)};
    auto connection = std::make_shared<WorkerConnection>(stream, context);
    std::weak_ptr<WorkerConnection> weak = connection;
    const v1::Welcome welcome = m_scheduler.connect(message.hello(), [weak](v1::SchedulerMessage&& m) {
      if (auto c = weak.lock()) c->push(std::move(m));
    });
    const std::string id = welcome.worker_id();
    connection->flush();  // the Welcome, which connect() queued first
    grpc::Status result = grpc::Status::OK;
    while (stream->Read(&message)) {
      switch (message.message_case()) {
        case v1::WorkerMessage::kRequest: m_scheduler.request_work(id, message.request().slots()); break;
        case v1::WorkerMessage::kResult:
          // A result for a lease taken back (a duplicate that lost, an expired lease) is
          // normal; a malformed one is the worker's fault and is logged.
          if (auto ok = m_scheduler.complete(id, message.result()); !ok)
            logger()->log(ok.error().code == ErrorCode::not_found ? spdlog::level::debug : spdlog::level::warn,
                          "worker {}: {}", id, ok.error().message);
          break;
        case v1::WorkerMessage::kFailure: m_scheduler.fail(id, message.failure()); break;
        case v1::WorkerMessage::kHeartbeat: m_scheduler.renew(id, message.heartbeat()); break;
        case v1::WorkerMessage::kRecords:
          // A batch that does not parse ends the stream (the worker is broken); one the
          // scheduler could not store or over the limit is dropped, and work goes on.
          if (auto ok = m_scheduler.share_records(id, message.records()); !ok) {
            logger()->warn("worker {}: {}", id, ok.error().message);
            if (ok.error().code == ErrorCode::invalid_input) result = status_of(ok.error());
          }
          break;
        case v1::WorkerMessage::kHello:
          result = {grpc::StatusCode::INVALID_ARGUMENT, "a second hello on one stream"};
          break;
        default: result = {grpc::StatusCode::INVALID_ARGUMENT, "an empty or unknown worker message"}; break;
      }
      if (!result.ok()) break;
      connection->flush();
    }
    m_scheduler.worker_gone(id);
    connection->close();  // no write after this handler returns, whoever holds a reference
    return result;
  }

 private:
  Scheduler& m_scheduler;
  const ServerConfig& m_config;
};

}  // namespace

struct FarmServer::Impl {
  ServerConfig config;
  std::unique_ptr<BlobServiceImpl> blobs;
  std::unique_ptr<RenderServiceImpl> render;
  std::unique_ptr<WorkerServiceImpl> workers;
  std::unique_ptr<grpc::Server> server;
  int port = 0;
  std::once_flag shut;
};

FarmServer::FarmServer(std::unique_ptr<Impl> impl) : m_impl(std::move(impl)) {}

FarmServer::~FarmServer() { shutdown(); }

Expected<std::unique_ptr<FarmServer>> FarmServer::start(Scheduler& scheduler, JobStore& store,
                                                         const ServerConfig& config) {
  auto impl = std::make_unique<Impl>();
  impl->config = config;
  auto credentials = farm::server_credentials(config.tls_cert, config.tls_key);
  if (!credentials) return unexpected(credentials.error());
  const auto temp = store.blob_path(std::string(64, '0')).parent_path().parent_path();
  impl->blobs = std::make_unique<BlobServiceImpl>(store, impl->config, temp);
  impl->render = std::make_unique<RenderServiceImpl>(scheduler, impl->config);
  impl->workers = std::make_unique<WorkerServiceImpl>(scheduler, impl->config);
  grpc::EnableDefaultHealthCheckService(true);
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  grpc::ServerBuilder builder;
  builder.AddListeningPort(config.address, *credentials, &impl->port);
  builder.SetMaxReceiveMessageSize(config.max_message_bytes);
  builder.SetMaxSendMessageSize(config.max_message_bytes);
  // Accept the clients' keepalive pings (every 20 s, also while a stream is idle).
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_PERMIT_WITHOUT_CALLS, 1);
  builder.AddChannelArgument(GRPC_ARG_HTTP2_MIN_RECV_PING_INTERVAL_WITHOUT_DATA_MS, 10'000);
  builder.AddChannelArgument(GRPC_ARG_HTTP2_MAX_PING_STRIKES, 0);
  builder.RegisterService(impl->blobs.get());
  builder.RegisterService(impl->render.get());
  builder.RegisterService(impl->workers.get());
  impl->server = builder.BuildAndStart();
  if (!impl->server || impl->port == 0)
    return fail(ErrorCode::io, "--listen " + config.address + ": cannot listen there (in use, or not an address)");
  logger()->info("scheduler listening on {} (port {}){}{}", config.address, impl->port,
                 config.token.empty() ? "" : ", token required", config.tls_cert.empty() ? "" : ", TLS");
  return std::unique_ptr<FarmServer>(new FarmServer(std::move(impl)));
}

int FarmServer::port() const { return m_impl->port; }

void FarmServer::shutdown() {
  std::call_once(m_impl->shut, [&] {
    if (m_impl->server) m_impl->server->Shutdown(std::chrono::system_clock::now() + std::chrono::seconds(2));
  });
}

void FarmServer::wait() {
  if (m_impl->server) m_impl->server->Wait();
}

}  // namespace rod::server
