#pragma once
/// What the farm's service and system tests share: an in-process scheduler on a free
/// loopback port, a small scene uploaded as a bundle, job specs, and a fake worker that
/// speaks WorkerService by hand (so a test decides when it asks, renders or fails).
#include <gtest/gtest.h>

#include <chrono>
#include <condition_variable>
#include <deque>
#include <filesystem>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

#include <fmt/format.h>
#include <grpcpp/grpcpp.h>

#include "farm/grpc_support.h"
#include "farm/job_settings.h"
#include "farm/sha256.h"
#include "rod/v1/blob_service.grpc.pb.h"
#include "rod/v1/render_service.grpc.pb.h"
#include "rod/v1/worker_service.grpc.pb.h"
#include "rpc/farm_server.h"
#include "scheduler/scheduler.h"
#include "store/job_store.h"
#include "test_paths.h"

namespace rod::test {

namespace v1 = rod::v1;
using namespace std::chrono_literals;

/// A room-less scene: a grey floor and ball under a spherical lamp (Radiance text).
inline const char* kSmallScene =
    "void light lamp 0 0 3 40 40 40\n"
    "lamp sphere bulb 0 0 4 0.6 -0.6 2 0.25\n"
    "void plastic grey 0 0 5 .5 .5 .5 0 0\n"
    "grey polygon floor 0 0 12 -3 -3 0  3 -3 0  3 3 0  -3 3 0\n"
    "void plastic red 0 0 5 .7 .1 .1 0 0\n"
    "red sphere ball 0 0 4 0 0 0.5 0.5\n";
inline const char* kSmallView = "-vtv -vp 0 -4 1.2 -vd 0 1 -0.2 -vu 0 0 1 -vh 50 -vv 50";

/// A fresh folder named after the running test.
inline std::filesystem::path test_dir() {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  return temp_dir((std::string(info->test_suite_name()) + "-" + info->name()).c_str());
}

/// Path settings of a small uniform job: `size` x `size` pixels, `spp`, `tiles`.
inline v1::JobSpec small_job(const std::string& scene_sha, int size = 32, int spp = 2, int tiles = 4,
                             int frames = 1) {
  v1::JobSpec spec;
  spec.set_name("test");
  auto* f = spec.mutable_bundle()->add_files();
  f->set_path("scene/small.rad");
  f->set_sha256(scene_sha);
  f->set_size(std::strlen(kSmallScene));
  spec.mutable_bundle()->add_scene_files("scene/small.rad");
  farm::JobSettings s;
  s.render.method = Method::path;
  s.render.spp = spp;
  s.guidance.min_rays = s.guidance.max_rays = spp;
  s.x_max = s.y_max = size;
  s.tiles = tiles;
  *spec.mutable_settings() = farm::settings_to_proto(s);
  for (int k = 0; k < frames; ++k) {
    auto* frame = spec.add_frames();
    frame->set_number(k + 1);
    frame->set_view(kSmallView);
  }
  return spec;
}

/// Waits (polling, with a deadline) until `done()`; false on timeout.
inline bool eventually(const std::function<bool()>& done, std::chrono::milliseconds timeout = 20s) {
  const auto end = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < end) {
    if (done()) return true;
    std::this_thread::sleep_for(5ms);
  }
  return done();
}

/// A scheduler in this process, with its store in `dir`.
struct InProcessFarm {
  std::filesystem::path dir;
  std::unique_ptr<server::JobStore> store;
  std::unique_ptr<server::Scheduler> scheduler;
  std::unique_ptr<server::FarmServer> server;
  std::shared_ptr<grpc::Channel> channel;
  std::string token;

  explicit InProcessFarm(std::filesystem::path d, server::SchedulerOptions options = {},
                         server::ServerConfig config = {})
      : dir(std::move(d)) {
    start(options, config);
  }

  void start(server::SchedulerOptions options = {}, server::ServerConfig config = {}) {
    auto s = server::JobStore::open(dir / "store");
    EXPECT_TRUE(s) << s.error().message;
    store = std::move(*s);
    auto sch = server::Scheduler::open(*store, options, dir / "store" / "work");
    EXPECT_TRUE(sch) << sch.error().message;
    scheduler = std::move(*sch);
    config.address = "127.0.0.1:0";
    token = config.token;
    auto srv = server::FarmServer::start(*scheduler, *store, config);
    EXPECT_TRUE(srv) << srv.error().message;
    server = std::move(*srv);
    grpc::ChannelArguments args;
    args.SetMaxSendMessageSize(256 << 20);
    channel = grpc::CreateCustomChannel(address(), grpc::InsecureChannelCredentials(), args);
  }

  /// Stops everything as a crash would leave the store (nothing is flushed specially).
  void stop() {
    server.reset();
    scheduler.reset();
    store.reset();
  }

  std::string address() const { return fmt::format("127.0.0.1:{}", server->port()); }

  void prepare(grpc::ClientContext& c, std::chrono::milliseconds deadline = 10s) const {
    c.set_deadline(std::chrono::system_clock::now() + deadline);
    if (!token.empty()) c.AddMetadata("authorization", "Bearer " + token);
  }

  /// Uploads bytes as one blob; returns its hash.
  std::string upload(const std::string& bytes) {
    const std::string sha = farm::sha256_hex({reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size()});
    auto stub = v1::BlobService::NewStub(channel);
    grpc::ClientContext c;
    prepare(c);
    v1::UploadBlobsResponse reply;
    auto w = stub->UploadBlobs(&c, &reply);
    v1::UploadBlobsRequest r;
    r.set_sha256(sha);
    r.set_data(bytes);
    r.set_last(true);
    w->Write(r);
    w->WritesDone();
    const auto status = w->Finish();
    EXPECT_TRUE(status.ok()) << status.error_message();
    return sha;
  }

  grpc::Status submit(const v1::JobSpec& spec, std::string* id = nullptr) {
    auto stub = v1::RenderService::NewStub(channel);
    grpc::ClientContext c;
    prepare(c);
    v1::SubmitJobRequest request;
    *request.mutable_spec() = spec;
    v1::SubmitJobResponse response;
    auto status = stub->SubmitJob(&c, request, &response);
    if (id) *id = response.job_id();
    return status;
  }

  v1::JobStatus job(const std::string& id) {
    auto stub = v1::RenderService::NewStub(channel);
    grpc::ClientContext c;
    prepare(c);
    v1::GetJobRequest request;
    request.set_job_id(id);
    v1::GetJobResponse response;
    const auto status = stub->GetJob(&c, request, &response);
    EXPECT_TRUE(status.ok()) << status.error_message();
    return response.status();
  }

  /// The job's result files by name.
  std::map<std::string, std::string> fetch(const std::string& id) {
    auto stub = v1::RenderService::NewStub(channel);
    grpc::ClientContext c;
    prepare(c);
    v1::FetchResultRequest request;
    request.set_job_id(id);
    auto reader = stub->FetchResult(&c, request);
    std::map<std::string, std::string> files;
    v1::FetchResultResponse chunk;
    while (reader->Read(&chunk)) files[chunk.file_name()] += chunk.data();
    const auto status = reader->Finish();
    EXPECT_TRUE(status.ok()) << status.error_message();
    return files;
  }
};

/// A worker driven by the test: it says hello, then does only what the test asks.
class FakeWorker {
 public:
  FakeWorker(const InProcessFarm& farm, const std::string& id) : m_stub(v1::WorkerService::NewStub(farm.channel)) {
    if (!farm.token.empty()) m_context.AddMetadata("authorization", "Bearer " + farm.token);
    m_stream = m_stub->Connect(&m_context);
    v1::WorkerMessage hello;
    hello.mutable_hello()->set_worker_id(id);
    hello.mutable_hello()->set_cores(1);
    hello.mutable_hello()->set_version(ROD_VERSION);
    hello.mutable_hello()->set_protocol(farm::kFarmProtocol);
    m_stream->Write(hello);
    m_reader = std::thread([this] {
      v1::SchedulerMessage m;
      while (m_stream->Read(&m)) {
        std::lock_guard lock(m_mutex);
        m_inbox.push_back(m);
        m_ready.notify_all();
      }
      std::lock_guard lock(m_mutex);
      m_closed = true;
      m_ready.notify_all();
    });
    auto welcome = next([](const v1::SchedulerMessage& m) { return m.has_welcome(); });
    EXPECT_TRUE(welcome.has_value());
  }
  ~FakeWorker() { close(); }

  void close() {
    if (!m_reader.joinable()) return;
    if (!closed()) {
      m_stream->WritesDone();
      m_context.TryCancel();
    }
    m_reader.join();
    m_status = m_stream->Finish();
  }

  bool send(const v1::WorkerMessage& m) {
    std::lock_guard lock(m_write);
    return m_stream->Write(m);
  }
  void request(std::uint32_t slots = 1) {
    v1::WorkerMessage m;
    m.mutable_request()->set_slots(slots);
    send(m);
  }
  /// The next message that matches (earlier ones that do not match stay queued).
  std::optional<v1::SchedulerMessage> next(const std::function<bool(const v1::SchedulerMessage&)>& match,
                                           std::chrono::milliseconds timeout = 20s) {
    std::unique_lock lock(m_mutex);
    const auto end = std::chrono::steady_clock::now() + timeout;
    for (;;) {
      for (auto it = m_inbox.begin(); it != m_inbox.end(); ++it)
        if (match(*it)) {
          auto m = *it;
          m_inbox.erase(it);
          return m;
        }
      if (m_closed || m_ready.wait_until(lock, end) == std::cv_status::timeout) {
        for (auto it = m_inbox.begin(); it != m_inbox.end(); ++it)
          if (match(*it)) {
            auto m = *it;
            m_inbox.erase(it);
            return m;
          }
        return std::nullopt;
      }
    }
  }
  std::optional<v1::TileLease> lease(std::chrono::milliseconds timeout = 20s) {
    auto m = next([](const v1::SchedulerMessage& s) { return s.has_lease(); }, timeout);
    if (!m) return std::nullopt;
    return m->lease();
  }
  /// Asks for one lease and waits for it.
  std::optional<v1::TileLease> take() {
    request(1);
    return lease();
  }
  /// Returns pixels of `value` of the right size for `lease` (an adaptive first pass's
  /// with a variance of `value` and a cost of `cost` rays).
  void finish(const v1::TileLease& lease, float value = 0.0f, float cost = 1.0f) {
    v1::WorkerMessage m;
    const std::size_t pixels = std::size_t(lease.rect().x1() - lease.rect().x0()) *
                               std::size_t(lease.rect().y1() - lease.rect().y0());
    std::string rgb(pixels * 3 * sizeof(float), '\0');
    for (std::size_t i = 0; i < pixels * 3; ++i) std::memcpy(&rgb[i * sizeof(float)], &value, sizeof(float));
    m.mutable_result()->set_lease_id(lease.lease_id());
    m.mutable_result()->set_rgb(std::move(rgb));
    if (lease.variance()) {
      std::string variance(pixels * sizeof(float), '\0'), costs(pixels * sizeof(float), '\0');
      for (std::size_t i = 0; i < pixels; ++i) {
        std::memcpy(&variance[i * sizeof(float)], &value, sizeof(float));
        std::memcpy(&costs[i * sizeof(float)], &cost, sizeof(float));
      }
      m.mutable_result()->set_variance(std::move(variance));
      m.mutable_result()->set_cost(std::move(costs));
    }
    send(m);
  }
  /// Reports `lease` as failed with `reason`.
  void fail(const v1::TileLease& lease, const std::string& reason) {
    v1::WorkerMessage m;
    m.mutable_failure()->set_lease_id(lease.lease_id());
    m.mutable_failure()->set_reason(reason);
    send(m);
  }
  bool closed() {
    std::lock_guard lock(m_mutex);
    return m_closed;
  }
  grpc::Status status() {
    close();
    return m_status;
  }

 private:
  std::unique_ptr<v1::WorkerService::Stub> m_stub;
  grpc::ClientContext m_context;
  std::unique_ptr<grpc::ClientReaderWriter<v1::WorkerMessage, v1::SchedulerMessage>> m_stream;
  std::mutex m_write, m_mutex;
  std::condition_variable m_ready;
  std::deque<v1::SchedulerMessage> m_inbox;
  bool m_closed = false;
  std::thread m_reader;
  grpc::Status m_status;
};

}  // namespace rod::test
