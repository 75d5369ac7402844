// The scheduler's dispatch throughput and lease latency (issue #5): an in-process
// rod-server (gRPC on loopback, SQLite store on disk) and fake workers that return
// every tile at once, so that only the scheduler's own work is measured: lease,
// result, commit, event. Prints one JSON object.
//
//   farm_dispatch [--workers N] [--slots K] [--tiles T] [--latency-leases L] [--dir D]
//
// Throughput: each worker keeps K leases in flight (it asks for K, and for one more
// per result). Latency: one worker, one slot, the time from WorkRequest to its lease.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include <fmt/format.h>
#include <grpcpp/grpcpp.h>

#include "farm/grpc_support.h"
#include "farm/job_settings.h"
#include "farm/sha256.h"
#include "rod/core/log.h"
#include "rod/v1/blob_service.grpc.pb.h"
#include "rod/v1/render_service.grpc.pb.h"
#include "rod/v1/worker_service.grpc.pb.h"
#include "rpc/farm_server.h"
#include "scheduler/scheduler.h"
#include "store/job_store.h"

namespace {

namespace v1 = rod::v1;
using Clock = std::chrono::steady_clock;

const char* kScene = "void plastic grey 0 0 5 .5 .5 .5 0 0\ngrey sphere ball 0 0 4 0 0 0 1\n";

std::string upload(const std::shared_ptr<grpc::Channel>& channel) {
  const std::string bytes = kScene;
  const std::string sha = rod::farm::sha256_hex({reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size()});
  auto stub = v1::BlobService::NewStub(channel);
  grpc::ClientContext c;
  v1::UploadBlobsResponse reply;
  auto w = stub->UploadBlobs(&c, &reply);
  v1::UploadBlobsRequest r;
  r.set_sha256(sha);
  r.set_data(bytes);
  r.set_last(true);
  w->Write(r);
  w->WritesDone();
  w->Finish();
  return sha;
}

std::string submit(const std::shared_ptr<grpc::Channel>& channel, const std::string& sha, int side, int tiles) {
  v1::JobSpec spec;
  auto* f = spec.mutable_bundle()->add_files();
  f->set_path("s.rad");
  f->set_sha256(sha);
  spec.mutable_bundle()->add_scene_files("s.rad");
  rod::farm::JobSettings s;
  s.render.spp = 1;
  s.guidance.min_rays = s.guidance.max_rays = 1;
  s.x_max = s.y_max = side;
  s.pixel_aspect = 0;
  s.tiles = tiles;
  *spec.mutable_settings() = rod::farm::settings_to_proto(s);
  auto* frame = spec.add_frames();
  frame->set_number(1);
  frame->set_view("-vtv -vp 0 -5 0 -vd 0 1 0 -vu 0 0 1 -vh 40 -vv 40");
  auto stub = v1::RenderService::NewStub(channel);
  grpc::ClientContext c;
  v1::SubmitJobRequest request;
  *request.mutable_spec() = spec;
  v1::SubmitJobResponse response;
  const auto status = stub->SubmitJob(&c, request, &response);
  if (!status.ok()) std::fprintf(stderr, "submit: %s\n", status.error_message().c_str());
  return response.job_id();
}

using Stream = grpc::ClientReaderWriter<v1::WorkerMessage, v1::SchedulerMessage>;

std::unique_ptr<Stream> connect(v1::WorkerService::Stub& stub, grpc::ClientContext& context, const std::string& id) {
  auto stream = stub.Connect(&context);
  v1::WorkerMessage hello;
  hello.mutable_hello()->set_worker_id(id);
  hello.mutable_hello()->set_version(ROD_VERSION);
  hello.mutable_hello()->set_protocol(rod::farm::kFarmProtocol);
  stream->Write(hello);
  v1::SchedulerMessage welcome;
  stream->Read(&welcome);
  return stream;
}

/// A fake worker: answers every lease at once with black pixels; stops when told.
void fake_worker(const std::shared_ptr<grpc::Channel>& channel, grpc::ClientContext& context, const std::string& id,
                 int slots, std::atomic<std::uint64_t>& results, const std::atomic<bool>& stop) {
  auto stub = v1::WorkerService::NewStub(channel);
  auto stream = connect(*stub, context, id);
  v1::WorkerMessage ask;
  ask.mutable_request()->set_slots(std::uint32_t(slots));
  stream->Write(ask);
  v1::SchedulerMessage m;
  v1::WorkerMessage reply;
  v1::WorkerMessage more;
  more.mutable_request()->set_slots(1);
  while (!stop && stream->Read(&m)) {
    if (!m.has_lease()) continue;
    const auto& r = m.lease().rect();
    const std::size_t bytes = std::size_t(r.x1() - r.x0()) * std::size_t(r.y1() - r.y0()) * 12;
    reply.mutable_result()->set_lease_id(m.lease().lease_id());
    reply.mutable_result()->mutable_rgb()->assign(bytes, '\0');
    // As rod-worker does: the result may wait for the next request to go out with it.
    stream->Write(reply, grpc::WriteOptions().set_buffer_hint());
    stream->Write(more);
    ++results;
  }
  stream->Finish();
}

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, std::size_t(p * double(v.size() - 1) + 0.5))];
}

}  // namespace

int main(int argc, char** argv) {
  int workers = 4, slots = 16, tiles = 65536, latency_leases = 2000;
  std::string dir = "/tmp/rod-farm-dispatch";
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string a = argv[i];
    if (a == "--workers") workers = std::atoi(argv[i + 1]);
    else if (a == "--slots") slots = std::atoi(argv[i + 1]);
    else if (a == "--tiles") tiles = std::atoi(argv[i + 1]);
    else if (a == "--latency-leases") latency_leases = std::atoi(argv[i + 1]);
    else if (a == "--dir") dir = argv[i + 1];
  }
  rod::logger()->set_level(spdlog::level::err);
  std::filesystem::remove_all(dir);
  auto store = rod::server::JobStore::open(dir);
  if (!store) return 1;
  rod::server::SchedulerOptions options;
  options.duplicate_slow_tiles = false;
  auto scheduler = rod::server::Scheduler::open(**store, options, std::filesystem::path(dir) / "work");
  rod::server::ServerConfig config;
  config.address = "127.0.0.1:0";
  auto server = rod::server::FarmServer::start(**scheduler, **store, config);
  if (!server) return 1;
  auto channel = grpc::CreateChannel(fmt::format("127.0.0.1:{}", (*server)->port()), grpc::InsecureChannelCredentials());
  const std::string sha = upload(channel);
  const int side = int(std::ceil(std::sqrt(double(tiles))));

  // Throughput: a job of `tiles` one-pixel tiles, N fake workers.
  const std::string job = submit(channel, sha, side, tiles);
  auto stub = v1::RenderService::NewStub(channel);
  auto tiles_done = [&] {
    grpc::ClientContext c;
    v1::GetJobRequest request;
    request.set_job_id(job);
    v1::GetJobResponse response;
    stub->GetJob(&c, request, &response);
    return response.status();
  };
  while (tiles_done().tiles() < std::uint64_t(tiles)) std::this_thread::sleep_for(std::chrono::milliseconds(2));
  std::atomic<std::uint64_t> results{0};
  std::atomic<bool> stop{false};
  const auto t0 = Clock::now();
  std::vector<std::thread> threads;
  std::vector<std::unique_ptr<grpc::ClientContext>> contexts;
  for (int k = 0; k < workers; ++k) contexts.push_back(std::make_unique<grpc::ClientContext>());
  for (int k = 0; k < workers; ++k)
    threads.emplace_back([&, k] { fake_worker(channel, *contexts[std::size_t(k)], fmt::format("fake-{}", k), slots, results, stop); });
  while (tiles_done().tiles_done() < std::uint64_t(tiles)) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  const double seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  stop = true;
  for (auto& c : contexts) c->TryCancel();  // the workers wait in Read for leases that no longer come
  for (auto& t : threads) t.join();

  // Latency: one worker, one slot, WorkRequest -> lease, and TileResult -> its commit
  // (seen as the next lease's arrival, since the worker asks again only after).
  const std::string job2 = submit(channel, sha, side, latency_leases);
  while (true) {
    grpc::ClientContext c;
    v1::GetJobRequest request;
    request.set_job_id(job2);
    v1::GetJobResponse response;
    stub->GetJob(&c, request, &response);
    if (response.status().tiles() >= std::uint64_t(latency_leases)) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  std::vector<double> latency_us;
  {
    auto wstub = v1::WorkerService::NewStub(channel);
    grpc::ClientContext context;
    auto stream = connect(*wstub, context, "latency");
    v1::WorkerMessage ask, reply;
    ask.mutable_request()->set_slots(1);
    v1::SchedulerMessage m;
    for (int k = 0; k < latency_leases; ++k) {
      const auto t = Clock::now();
      stream->Write(ask);
      do {
        if (!stream->Read(&m)) break;
      } while (!m.has_lease());
      latency_us.push_back(std::chrono::duration<double, std::micro>(Clock::now() - t).count());
      const auto& r = m.lease().rect();
      reply.mutable_result()->set_lease_id(m.lease().lease_id());
      reply.mutable_result()->mutable_rgb()->assign(std::size_t(r.x1() - r.x0()) * std::size_t(r.y1() - r.y0()) * 12, '\0');
      stream->Write(reply);
    }
    context.TryCancel();
    stream->Finish();
  }
  const auto counters = (*scheduler)->counters();
  std::printf(
      "{\"workers\": %d, \"slots\": %d, \"tiles\": %d, \"seconds\": %.4f, \"tiles_per_second\": %.1f, "
      "\"results\": %llu, \"lease_latency_us\": {\"p50\": %.1f, \"p90\": %.1f, \"p99\": %.1f}, \"leases\": %llu}\n",
      workers, slots, tiles, seconds, double(tiles) / seconds, (unsigned long long)results.load(),
      percentile(latency_us, 0.5), percentile(latency_us, 0.9), percentile(latency_us, 0.99),
      (unsigned long long)counters.leases);
  return 0;
}
