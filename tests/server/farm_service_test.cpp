// The scheduler's gRPC services in-process: every RPC with good and bad requests (bad
// ones get the status gRPC intends and never crash the server), demand-driven leases,
// lease expiry, duplicates of slow tiles, tile failures, cancellation, the centralised
// cache hub, and a restart on the same store that keeps every committed tile.
#include <gtest/gtest.h>
#include <grpcpp/generic/generic_stub.h>

#include <atomic>
#include <cstring>
#include <fstream>
#include <set>

#include <nlohmann/json.hpp>

#include "farm_test_support.h"
#include "rod/cache/record_io.h"
#include "rod/guidance/selective_render.h"
#include "rod/image/image_io.h"
#include "rod/render/renderer.h"
#include "rod/scene/scene.h"
#include "rod/scene/scene_loader.h"
#include "cache_peers.h"
#include "farm/lease_maps.h"
#include "farm/sha256.h"
#include "tile_renderer.h"
#include "worker_client.h"

namespace rod::test {
namespace {

/// Submits a 32 x 32, 1-spp small_job of `tiles` tiles to `farm`: its id, "" if refused.
std::string submit_small(InProcessFarm& farm, int tiles) {
  std::string id;
  return farm.submit(small_job(farm.upload(kSmallScene), 32, 1, tiles), &id).ok() ? id : std::string();
}

/// Frame 1 of job `id` as the farm returns it (FetchResult), read back from `dir`/name.
Expected<Image> fetched_frame(InProcessFarm& farm, const std::string& id, const std::filesystem::path& dir,
                              const std::string& name = "out.exr") {
  auto files = farm.fetch(id);
  if (!files.count("frame_0001.exr")) return fail(ErrorCode::not_found, "no frame_0001.exr fetched");
  std::ofstream(dir / name, std::ios::binary) << files["frame_0001.exr"];
  return read_image(dir / name);
}

/// A self-signed certificate for localhost (cert.pem, key.pem in `dir`), made with the
/// openssl tool; false without it.
bool make_localhost_certificate(const std::filesystem::path& dir) {
  const std::string make_cert = fmt::format(
      "openssl req -x509 -newkey rsa:2048 -nodes -days 2 -subj /CN=localhost "
      "-addext subjectAltName=DNS:localhost -keyout '{0}/key.pem' -out '{0}/cert.pem' >/dev/null 2>&1 && echo ok",
      dir.string());
  return command_output(make_cert).find("ok") != std::string::npos;
}

/// The error a submit of `spec` gets.
grpc::Status submit_error(InProcessFarm& farm, const v1::JobSpec& spec) { return farm.submit(spec); }

TEST(FarmService, SubmitRefusesBadSettingsNamingTheField) {
  InProcessFarm farm(test_dir());
  const std::string sha = farm.upload(kSmallScene);
  v1::JobSpec spec = small_job(sha);
  spec.mutable_settings()->set_spp(0);
  auto status = submit_error(farm, spec);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find("settings.spp: 0 not in [1, 65536]"), std::string::npos)
      << status.error_message();

  spec = small_job(sha);
  spec.mutable_settings()->mutable_ic()->set_accuracy(-1);
  status = submit_error(farm, spec);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find("settings.ic.accuracy"), std::string::npos);

  spec = small_job(sha);
  spec.mutable_settings()->set_method(v1::METHOD_UNSPECIFIED);
  EXPECT_EQ(submit_error(farm, spec).error_code(), grpc::StatusCode::INVALID_ARGUMENT);

  spec = small_job(sha);
  spec.mutable_frames(0)->set_view("-vtv -vh nonsense");
  status = submit_error(farm, spec);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find("frames[0].view"), std::string::npos) << status.error_message();

  spec = small_job(sha);
  spec.clear_frames();
  EXPECT_EQ(submit_error(farm, spec).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
}

TEST(FarmService, SubmitRefusesPathsThatEscapeTheBundle) {
  InProcessFarm farm(test_dir());
  const std::string sha = farm.upload(kSmallScene);
  for (const char* bad : {"../x.rad", "/etc/passwd", "a/../../b", "a//b", "./a", "a\\b", ""}) {
    v1::JobSpec spec = small_job(sha);
    spec.mutable_bundle()->mutable_files(0)->set_path(bad);
    spec.mutable_bundle()->set_scene_files(0, bad);
    const auto status = submit_error(farm, spec);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << bad;
    EXPECT_NE(status.error_message().find("bundle.files[0].path"), std::string::npos) << status.error_message();
  }
}

TEST(FarmService, SubmitRefusesAPathTwiceAndSceneFilesNotInTheBundle) {
  InProcessFarm farm(test_dir());
  const std::string sha = farm.upload(kSmallScene);
  v1::JobSpec spec = small_job(sha);
  *spec.mutable_bundle()->add_files() = spec.bundle().files(0);
  auto status = submit_error(farm, spec);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find("bundle.files[1].path: \"scene/small.rad\" appears twice"), std::string::npos)
      << status.error_message();
  spec = small_job(sha);
  spec.mutable_bundle()->add_scene_files("scene/other.rad");
  status = submit_error(farm, spec);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find("bundle.scene_files[1]"), std::string::npos) << status.error_message();
}

TEST(FarmService, SubmitNeedsEveryBlobUploaded) {
  InProcessFarm farm(test_dir());
  const auto status = submit_error(farm, small_job(std::string(64, 'a')));
  EXPECT_EQ(status.error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_NE(status.error_message().find("was not uploaded"), std::string::npos);
}

TEST(FarmService, OversizedRequestsAreResourceExhausted) {
  server::ServerConfig config;
  config.max_message_bytes = 1 << 20;
  config.max_blob_bytes = 1000;
  InProcessFarm farm(test_dir(), {}, config);
  // A message over the server's limit.
  v1::JobSpec spec = small_job(std::string(64, 'a'));
  spec.set_name(std::string(2 << 20, 'x'));
  EXPECT_EQ(submit_error(farm, spec).error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  // Too many frames for the job limits.
  spec = small_job(farm.upload(kSmallScene), 32, 1, 4, 1);
  for (int k = 0; k < 100'001; ++k) *spec.add_frames() = spec.frames(0);
  spec.set_name("many");
  // (That request is itself ~8 MB, over the message limit: either way, RESOURCE_EXHAUSTED.)
  EXPECT_EQ(submit_error(farm, spec).error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  // A blob over --max-blob-bytes.
  auto stub = v1::BlobService::NewStub(farm.channel);
  grpc::ClientContext c;
  farm.prepare(c);
  v1::UploadBlobsResponse reply;
  auto w = stub->UploadBlobs(&c, &reply);
  const std::string big(2000, 'b');
  v1::UploadBlobsRequest r;
  r.set_sha256(farm::sha256_hex({reinterpret_cast<const std::uint8_t*>(big.data()), big.size()}));
  r.set_data(big);
  r.set_last(true);
  w->Write(r);
  w->WritesDone();
  EXPECT_EQ(w->Finish().error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  // Too many hashes in one HasBlobs.
  grpc::ClientContext c2;
  farm.prepare(c2);
  v1::HasBlobsRequest has;
  for (int k = 0; k < 10'001; ++k) has.add_sha256(std::string(64, 'c'));
  v1::HasBlobsResponse missing;
  EXPECT_EQ(stub->HasBlobs(&c2, has, &missing).error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
}

TEST(FarmService, BlobsAreCheckedAgainstTheirHash) {
  InProcessFarm farm(test_dir());
  auto stub = v1::BlobService::NewStub(farm.channel);
  {
    grpc::ClientContext c;
    farm.prepare(c);
    v1::UploadBlobsResponse reply;
    auto w = stub->UploadBlobs(&c, &reply);
    v1::UploadBlobsRequest r;
    r.set_sha256(std::string(64, 'd'));  // not the hash of "hello"
    r.set_data("hello");
    r.set_last(true);
    w->Write(r);
    w->WritesDone();
    const auto status = w->Finish();
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_NE(status.error_message().find("hash to"), std::string::npos);
  }
  const std::string sha = farm.upload("hello");
  {
    grpc::ClientContext c;
    farm.prepare(c);
    v1::HasBlobsRequest has;
    has.add_sha256(sha);
    has.add_sha256(std::string(64, 'e'));
    v1::HasBlobsResponse missing;
    ASSERT_TRUE(stub->HasBlobs(&c, has, &missing).ok());
    ASSERT_EQ(missing.missing_size(), 1);
    EXPECT_EQ(missing.missing(0), std::string(64, 'e'));
  }
  {
    grpc::ClientContext c;
    farm.prepare(c);
    v1::HasBlobsRequest has;
    has.add_sha256("not-a-hash");
    v1::HasBlobsResponse missing;
    EXPECT_EQ(stub->HasBlobs(&c, has, &missing).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  }
  {
    grpc::ClientContext c;
    farm.prepare(c);
    v1::FetchBlobRequest request;
    request.set_sha256(sha);
    auto reader = stub->FetchBlob(&c, request);
    std::string bytes;
    v1::FetchBlobResponse chunk;
    while (reader->Read(&chunk)) bytes += chunk.data();
    ASSERT_TRUE(reader->Finish().ok());
    EXPECT_EQ(bytes, "hello");
  }
  {
    grpc::ClientContext c;
    farm.prepare(c);
    v1::FetchBlobRequest request;
    request.set_sha256(std::string(64, 'f'));
    auto reader = stub->FetchBlob(&c, request);
    v1::FetchBlobResponse chunk;
    while (reader->Read(&chunk)) {
    }
    EXPECT_EQ(reader->Finish().error_code(), grpc::StatusCode::NOT_FOUND);
  }
}

TEST(FarmService, UnknownJobsAreNotFound) {
  InProcessFarm farm(test_dir());
  auto stub = v1::RenderService::NewStub(farm.channel);
  for (const char* id : {"j999", "", "x", "j0"}) {
    grpc::ClientContext c1, c2, c3, c4;
    farm.prepare(c1);
    farm.prepare(c2);
    farm.prepare(c3);
    farm.prepare(c4);
    v1::GetJobRequest get;
    get.set_job_id(id);
    v1::GetJobResponse got;
    EXPECT_EQ(stub->GetJob(&c1, get, &got).error_code(), grpc::StatusCode::NOT_FOUND) << id;
    v1::CancelJobRequest cancel;
    cancel.set_job_id(id);
    v1::CancelJobResponse cancelled;
    EXPECT_EQ(stub->CancelJob(&c2, cancel, &cancelled).error_code(), grpc::StatusCode::NOT_FOUND) << id;
    v1::WatchJobRequest watch;
    watch.set_job_id(id);
    auto events = stub->WatchJob(&c3, watch);
    v1::JobEvent e;
    while (events->Read(&e)) {
    }
    EXPECT_EQ(events->Finish().error_code(), grpc::StatusCode::NOT_FOUND) << id;
    v1::FetchResultRequest fetch;
    fetch.set_job_id(id);
    auto files = stub->FetchResult(&c4, fetch);
    v1::FetchResultResponse chunk;
    while (files->Read(&chunk)) {
    }
    EXPECT_EQ(files->Finish().error_code(), grpc::StatusCode::NOT_FOUND) << id;
  }
}

TEST(FarmService, WrongOrMissingTokenIsUnauthenticated) {
  server::ServerConfig config;
  config.token = "s3cret";
  InProcessFarm farm(test_dir(), {}, config);
  auto stub = v1::RenderService::NewStub(farm.channel);
  for (const char* token : {"", "wrong", "s3cre", "s3cret2"}) {
    grpc::ClientContext c;
    c.set_deadline(std::chrono::system_clock::now() + 10s);
    if (*token) c.AddMetadata("authorization", std::string("Bearer ") + token);
    v1::ListJobsRequest request;
    v1::ListJobsResponse response;
    EXPECT_EQ(stub->ListJobs(&c, request, &response).error_code(), grpc::StatusCode::UNAUTHENTICATED) << token;
  }
  grpc::ClientContext c;
  farm.prepare(c);  // the right token
  v1::ListJobsRequest request;
  v1::ListJobsResponse response;
  EXPECT_TRUE(stub->ListJobs(&c, request, &response).ok());
  // A worker with a wrong token is refused too.
  auto worker_stub = v1::WorkerService::NewStub(farm.channel);
  grpc::ClientContext wc;
  wc.AddMetadata("authorization", "Bearer nope");
  auto stream = worker_stub->Connect(&wc);
  v1::WorkerMessage hello;
  hello.mutable_hello()->set_version(ROD_VERSION);
  stream->Write(hello);
  stream->WritesDone();
  v1::SchedulerMessage m;
  while (stream->Read(&m)) {
  }
  EXPECT_EQ(stream->Finish().error_code(), grpc::StatusCode::UNAUTHENTICATED);
}

TEST(FarmService, WorkerMustSayHelloFirstWithItsVersion) {
  InProcessFarm farm(test_dir());
  auto stub = v1::WorkerService::NewStub(farm.channel);
  {
    grpc::ClientContext c;
    auto stream = stub->Connect(&c);
    v1::WorkerMessage m;
    m.mutable_request()->set_slots(1);
    stream->Write(m);
    stream->WritesDone();
    v1::SchedulerMessage r;
    while (stream->Read(&r)) {
    }
    EXPECT_EQ(stream->Finish().error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  }
  {
    grpc::ClientContext c;
    auto stream = stub->Connect(&c);
    v1::WorkerMessage m;
    m.mutable_hello()->set_version("0.0.0-other");
    stream->Write(m);
    stream->WritesDone();
    v1::SchedulerMessage r;
    while (stream->Read(&r)) {
    }
    EXPECT_EQ(stream->Finish().error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  }
  {  // RoD's version, but an older farm protocol (no FlushRecords, no adaptive passes)
    grpc::ClientContext c;
    auto stream = stub->Connect(&c);
    v1::WorkerMessage m;
    m.mutable_hello()->set_version(ROD_VERSION);
    m.mutable_hello()->set_protocol(farm::kFarmProtocol - 1);
    stream->Write(m);
    stream->WritesDone();
    v1::SchedulerMessage r;
    while (stream->Read(&r)) {
    }
    const auto status = stream->Finish();
    EXPECT_EQ(status.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
    EXPECT_NE(status.error_message().find("farm protocol"), std::string::npos) << status.error_message();
  }
}

TEST(FarmService, LeasesGoOnlyToWorkersThatAsk) {
  InProcessFarm farm(test_dir());
  FakeWorker idle(farm, "idle");
  FakeWorker busy(farm, "busy");
  std::string id;
  ASSERT_TRUE(farm.submit(small_job(farm.upload(kSmallScene), 32, 1, 4), &id).ok());
  ASSERT_TRUE(eventually([&] { return farm.job(id).tiles() == 4; }));
  EXPECT_EQ(farm.scheduler->counters().leases, 0u);  // nobody asked yet
  // Both idle workers were told of the job to load its scene before any lease.
  for (FakeWorker* w : {&idle, &busy}) {
    auto prepared = w->next([](const v1::SchedulerMessage& m) { return m.has_prepare(); });
    ASSERT_TRUE(prepared);
    EXPECT_EQ(prepared->prepare().job_id(), id);
    EXPECT_EQ(prepared->prepare().spec().frames_size(), 1);
  }
  busy.request(2);
  auto a = busy.lease();
  auto b = busy.lease();
  ASSERT_TRUE(a && b);
  EXPECT_FALSE(a->has_job());  // the job came before, as `prepare`
  EXPECT_FALSE(b->has_job());
  EXPECT_NE(a->tile_index(), b->tile_index());
  EXPECT_EQ(farm.scheduler->counters().leases, 2u);
  busy.finish(*a);
  busy.finish(*b);
  ASSERT_TRUE(eventually([&] { return farm.job(id).tiles_done() == 2; }));
  EXPECT_EQ(farm.scheduler->counters().leases, 2u);  // still nothing for the idle worker
}

TEST(FarmService, ExpiredLeaseIsReassigned) {
  server::SchedulerOptions options;
  options.lease_seconds = 0.3;
  options.duplicate_slow_tiles = false;
  InProcessFarm farm(test_dir(), options);
  std::string id;
  ASSERT_TRUE(farm.submit(small_job(farm.upload(kSmallScene), 32, 1, 1), &id).ok());
  FakeWorker silent(farm, "silent");
  silent.request(1);
  auto first = silent.lease();
  ASSERT_TRUE(first);
  FakeWorker other(farm, "other");
  other.request(1);
  auto second = other.lease(10s);  // arrives once the silent worker's lease expires
  ASSERT_TRUE(second);
  EXPECT_EQ(second->tile_index(), first->tile_index());
  EXPECT_NE(second->lease_id(), first->lease_id());
  EXPECT_TRUE(silent.next([](const v1::SchedulerMessage& m) { return m.has_cancel(); }, 5s));
  EXPECT_GE(farm.scheduler->counters().leases_expired, 1u);
  other.finish(*second);
  ASSERT_TRUE(eventually([&] { return farm.job(id).state() == v1::JOB_STATE_DONE; }));
  silent.finish(*first);  // too late: not a lease any more, and no harm done
  EXPECT_EQ(farm.job(id).tiles_done(), 1u);
}

TEST(FarmService, HeartbeatsKeepALease) {
  server::SchedulerOptions options;
  options.lease_seconds = 0.3;
  InProcessFarm farm(test_dir(), options);
  std::string id;
  ASSERT_TRUE(farm.submit(small_job(farm.upload(kSmallScene), 32, 1, 1), &id).ok());
  FakeWorker w(farm, "w");
  w.request(1);
  auto lease = w.lease();
  ASSERT_TRUE(lease);
  for (int k = 0; k < 10; ++k) {  // 1 s of renewals, three lease lifetimes
    v1::WorkerMessage hb;
    hb.mutable_heartbeat()->add_lease_ids(lease->lease_id());
    w.send(hb);
    std::this_thread::sleep_for(100ms);
  }
  EXPECT_EQ(farm.scheduler->counters().leases_expired, 0u);
  w.finish(*lease);
  ASSERT_TRUE(eventually([&] { return farm.job(id).state() == v1::JOB_STATE_DONE; }));
}

TEST(FarmService, BrokenStreamReturnsItsLeasesAtOnce) {
  server::SchedulerOptions options;
  options.lease_seconds = 3600;  // only the broken stream can free the tile
  InProcessFarm farm(test_dir(), options);
  std::string id;
  ASSERT_TRUE(farm.submit(small_job(farm.upload(kSmallScene), 32, 1, 1), &id).ok());
  auto gone = std::make_unique<FakeWorker>(farm, "gone");
  gone->request(1);
  auto first = gone->lease();
  ASSERT_TRUE(first);
  gone.reset();  // the stream breaks
  FakeWorker next(farm, "next");
  next.request(1);
  auto second = next.lease(10s);
  ASSERT_TRUE(second);
  EXPECT_EQ(second->tile_index(), first->tile_index());
}

TEST(FarmService, AnIdleWorkerTakesTheLeaseAnotherHoldsReadyNotACopy) {
  const auto dir = test_dir();
  InProcessFarm farm(dir);
  FakeWorker busy(farm, "busy");  // connected before the job is
  const std::string id = submit_small(farm, 2);
  ASSERT_FALSE(id.empty());
  busy.request(2);  // one to render, one held ready (rod-worker --prefetch 1)
  auto rendering = busy.lease();
  auto ready = busy.lease();
  ASSERT_TRUE(rendering && ready);
  ASSERT_NE(rendering->tile_index(), ready->tile_index());
  FakeWorker idle(farm, "idle");
  idle.request(1);
  auto taken = idle.lease();
  ASSERT_TRUE(taken);
  EXPECT_FALSE(taken->duplicate());  // the frame's last tile, not a copy of one being rendered
  EXPECT_EQ(taken->tile_index(), ready->tile_index());
  auto cancel = busy.next([](const v1::SchedulerMessage& m) { return m.has_cancel(); });
  ASSERT_TRUE(cancel);
  EXPECT_EQ(cancel->cancel().lease_id(), ready->lease_id());
  busy.finish(*ready, 0.5f);  // too late: the lease is no longer its own, the pixels are not taken
  busy.finish(*rendering, 0.25f);
  idle.finish(*taken, 0.75f);
  ASSERT_TRUE(eventually([&] { return farm.job(id).state() == v1::JOB_STATE_DONE; }));
  EXPECT_EQ(farm.job(id).tiles_rendered_twice(), 0u);
  auto image = fetched_frame(farm, id, dir);
  ASSERT_TRUE(image) << image.error().message;
  std::set<float> values(image->rgb.begin(), image->rgb.end());
  EXPECT_EQ(values, (std::set<float>{0.25f, 0.75f}));
}

TEST(FarmService, AWorkerThatAsksAheadWhileRenderingGetsNoCopyOfAnotherTile) {
  InProcessFarm farm(test_dir());
  const std::string id = submit_small(farm, 2);
  ASSERT_FALSE(id.empty());
  FakeWorker first(farm, "first"), second(farm, "second");
  auto mine = first.take(), theirs = second.take();
  ASSERT_TRUE(mine && theirs);
  ASSERT_NE(mine->tile_index(), theirs->tile_index());
  // Nothing is pending. Asking ahead with a lease in hand brings no duplicate of the other
  // worker's tile: that is for idle workers.
  first.request(1);
  EXPECT_FALSE(first.lease(500ms));
  // Once idle (its tile done), the same request is answered with a copy of the other's.
  first.finish(*mine, 0.25f);
  auto copy = first.lease();
  ASSERT_TRUE(copy);
  EXPECT_TRUE(copy->duplicate());
  EXPECT_EQ(copy->tile_index(), theirs->tile_index());
}

TEST(FarmService, AWorkerToldToFlushWithALeaseStillReadyIsToldAgainWhenIdle) {
  // Its first FlushRecords (the frame's last tile went elsewhere) came while it rendered
  // its first lease; the records of the second must not wait in its buffer.
  server::SchedulerOptions options;
  options.duplicate_slow_tiles = false;
  InProcessFarm farm(test_dir(), options);
  const std::string id = submit_small(farm, 4);
  ASSERT_FALSE(id.empty());
  FakeWorker busy(farm, "busy");
  busy.request(2);
  auto a = busy.lease(), b = busy.lease();
  ASSERT_TRUE(a && b);
  FakeWorker other(farm, "other");
  other.request(2);
  auto c = other.lease(), d = other.lease();
  ASSERT_TRUE(c && d);
  const auto is_flush = [](const v1::SchedulerMessage& m) { return m.has_flush(); };
  ASSERT_TRUE(busy.next(is_flush));  // the frame's last lease went to `other`
  other.finish(*c);
  other.finish(*d);
  busy.finish(*a);
  busy.finish(*b);
  ASSERT_TRUE(eventually([&] { return farm.job(id).state() == v1::JOB_STATE_DONE; }));
  busy.request(1);  // idle now, with b's records possibly buffered
  EXPECT_TRUE(busy.next(is_flush, 5s));
}

TEST(FarmService, IdleWorkerDuplicatesTheSlowestTileAndTheFirstResultWins) {
  const auto dir = test_dir();
  InProcessFarm farm(dir);
  const std::string id = submit_small(farm, 1);
  ASSERT_FALSE(id.empty());
  FakeWorker slow(farm, "slow");
  auto original = slow.take();
  ASSERT_TRUE(original);
  FakeWorker fast(farm, "fast");
  auto copy = fast.take();
  ASSERT_TRUE(copy);
  EXPECT_TRUE(copy->duplicate());
  EXPECT_EQ(copy->tile_index(), original->tile_index());
  fast.finish(*copy, 0.25f);
  auto cancel = slow.next([](const v1::SchedulerMessage& m) { return m.has_cancel(); });
  ASSERT_TRUE(cancel);
  EXPECT_EQ(cancel->cancel().lease_id(), original->lease_id());
  ASSERT_TRUE(eventually([&] { return farm.job(id).state() == v1::JOB_STATE_DONE; }));
  slow.finish(*original, 0.75f);  // the loser's pixels are not taken
  auto image = fetched_frame(farm, id, dir);
  ASSERT_TRUE(image) << image.error().message;
  EXPECT_FLOAT_EQ(image->rgb[0], 0.25f);
}

TEST(FarmService, TileThatFailsTooOftenFailsItsJobWithTheReason) {
  server::SchedulerOptions options;
  options.max_tile_failures = 3;
  options.max_worker_failures = 100;
  InProcessFarm farm(test_dir(), options);
  std::string id;
  ASSERT_TRUE(farm.submit(small_job(farm.upload(kSmallScene), 32, 1, 1), &id).ok());
  FakeWorker w(farm, "w");
  for (int attempt = 0; attempt < 3; ++attempt) {
    w.request(1);
    auto lease = w.lease();
    ASSERT_TRUE(lease) << attempt;
    w.fail(*lease, "out of memory");
  }
  ASSERT_TRUE(eventually([&] { return farm.job(id).state() == v1::JOB_STATE_FAILED; }));
  const auto status = farm.job(id);
  EXPECT_NE(status.error().find("failed 3 times"), std::string::npos) << status.error();
  EXPECT_NE(status.error().find("out of memory"), std::string::npos) << status.error();
}

TEST(FarmService, WorkerThatFailsRepeatedlyIsSetAside) {
  server::SchedulerOptions options;
  options.max_tile_failures = 100;
  options.max_worker_failures = 2;
  InProcessFarm farm(test_dir(), options);
  std::string id;
  ASSERT_TRUE(farm.submit(small_job(farm.upload(kSmallScene), 32, 1, 4), &id).ok());
  FakeWorker bad(farm, "bad");
  for (int k = 0; k < 2; ++k) {
    bad.request(1);
    auto lease = bad.lease();
    ASSERT_TRUE(lease);
    bad.fail(*lease, "broken GPU");
  }
  bad.request(1);
  EXPECT_FALSE(bad.lease(500ms));  // set aside: no more leases
  FakeWorker good(farm, "good");
  good.request(1);
  EXPECT_TRUE(good.lease());
}

TEST(FarmService, CancelWithdrawsLeasesAndFreesWorkers) {
  InProcessFarm farm(test_dir());
  const std::string sha = farm.upload(kSmallScene);
  std::string first, second;
  ASSERT_TRUE(farm.submit(small_job(sha, 32, 1, 2), &first).ok());
  FakeWorker w(farm, "w");
  w.request(1);
  auto lease = w.lease();
  ASSERT_TRUE(lease);
  EXPECT_EQ(lease->job_id(), first);
  auto stub = v1::RenderService::NewStub(farm.channel);
  {
    grpc::ClientContext c;
    farm.prepare(c);
    v1::CancelJobRequest request;
    request.set_job_id(first);
    v1::CancelJobResponse response;
    ASSERT_TRUE(stub->CancelJob(&c, request, &response).ok());
    EXPECT_EQ(response.status().state(), v1::JOB_STATE_CANCELLED);
  }
  auto cancel = w.next([](const v1::SchedulerMessage& m) { return m.has_cancel(); });
  ASSERT_TRUE(cancel);
  EXPECT_EQ(cancel->cancel().lease_id(), lease->lease_id());
  ASSERT_TRUE(farm.submit(small_job(sha, 32, 1, 2), &second).ok());
  w.request(1);
  auto next = w.lease();
  ASSERT_TRUE(next);
  EXPECT_EQ(next->job_id(), second);  // the worker is free for other work
  {
    grpc::ClientContext c;
    farm.prepare(c);
    v1::CancelJobRequest request;
    request.set_job_id(first);
    v1::CancelJobResponse response;
    EXPECT_EQ(stub->CancelJob(&c, request, &response).error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  }
}

TEST(FarmService, CentralisedCacheSendsEachWorkerTheRecordsItHasNotSeen) {
  InProcessFarm farm(test_dir());
  v1::JobSpec spec = small_job(farm.upload(kSmallScene), 32, 1, 4);
  spec.mutable_settings()->set_method(v1::METHOD_IC);
  spec.set_cache_mode(v1::CACHE_MODE_CENTRALISED);
  std::string id;
  ASSERT_TRUE(farm.submit(spec, &id).ok());
  auto batch_of = [&](float x) {
    IrradianceRecord r;
    r.position = Vec3f(x, 0, 0);
    r.normal = Vec3f(0, 0, 1);
    r.radius = 0.5f;
    const auto bytes = serialize_batch(std::vector<IrradianceRecord>{r});
    v1::WorkerMessage m;
    m.mutable_records()->set_job_id(id);
    m.mutable_records()->set_records(std::string(bytes.begin(), bytes.end()));
    m.mutable_records()->set_count(1);
    return m;
  };
  auto records_in = [](const v1::SchedulerMessage& m) {
    auto r = deserialize_batch({reinterpret_cast<const std::uint8_t*>(m.records().records().data()),
                                m.records().records().size()});
    return r ? *r : std::vector<IrradianceRecord>{};
  };
  FakeWorker a(farm, "a");
  a.request(1);
  ASSERT_TRUE(a.lease());
  a.send(batch_of(1));
  ASSERT_TRUE(eventually([&] { return farm.job(id).cache_records() == 1; }));
  // A worker new to the job gets the job's records before its first lease.
  FakeWorker b(farm, "b");
  b.request(1);
  auto warm = b.next([](const v1::SchedulerMessage& m) { return m.has_records() || m.has_lease(); });
  ASSERT_TRUE(warm && warm->has_records());
  ASSERT_EQ(records_in(*warm).size(), 1u);
  EXPECT_FLOAT_EQ(records_in(*warm)[0].position.x, 1.0f);
  ASSERT_TRUE(b.lease());
  // b's records go to a with a's next exchange, and a's own never come back to it.
  b.send(batch_of(2));
  ASSERT_TRUE(eventually([&] { return farm.job(id).cache_records() == 2; }));
  EXPECT_FALSE(b.next([](const v1::SchedulerMessage& m) { return m.has_records(); }, 200ms));
  a.send(batch_of(3));
  auto reply = a.next([](const v1::SchedulerMessage& m) { return m.has_records(); });
  ASSERT_TRUE(reply);
  ASSERT_EQ(records_in(*reply).size(), 1u);
  EXPECT_FLOAT_EQ(records_in(*reply)[0].position.x, 2.0f);
  // A batch for a job this scheduler does not know (one from before a restart) is
  // dropped, and the stream goes on.
  v1::WorkerMessage stranger = batch_of(4);
  stranger.mutable_records()->set_job_id("j999");
  a.send(stranger);
  std::this_thread::sleep_for(200ms);
  EXPECT_FALSE(a.closed());
  EXPECT_EQ(farm.job(id).cache_records(), 3u);
  // A batch that does not parse is refused: the stream ends with INVALID_ARGUMENT.
  v1::WorkerMessage junk;
  junk.mutable_records()->set_job_id(id);
  junk.mutable_records()->set_records("not a batch");
  a.send(junk);
  ASSERT_TRUE(eventually([&] { return a.closed(); }));  // the server ends the stream
  EXPECT_EQ(a.status().error_code(), grpc::StatusCode::INVALID_ARGUMENT);
}

/// `count` records 0.1 mm apart along x (ordered, so that their order can be checked).
std::vector<IrradianceRecord> records_along_x(std::size_t count) {
  std::vector<IrradianceRecord> records(count);
  for (std::size_t k = 0; k < records.size(); ++k) {
    records[k].position = Vec3f(float(k) * 1e-4f, 0, 0);
    records[k].normal = Vec3f(0, 0, 1);
    records[k].radius = 0.5f;
  }
  return records;
}

/// `records` as a cache file (-af) uploaded as a blob; its hash.
std::string upload_cache_file(InProcessFarm& farm, const std::vector<IrradianceRecord>& records) {
  CacheFileHeader header;
  header.description = "test";
  auto file = cache_file_bytes(header, records);
  EXPECT_TRUE(file) << file.error().message;
  return file ? farm.upload(std::string(file->begin(), file->end())) : std::string();
}

// -af: a cache file uploaded beside the bundle starts the job's cache; a worker gets its
// records before its first lease (in batches a message can hold), even in mode none. A
// file not uploaded, one that does not parse, or one for a path job is refused.
/// The record batches `w` is sent before its next lease, each decoded (a batch that does
/// not decode fails the test) and at most 32,768 records, appended to `records`.
void receive_batches_until_lease(FakeWorker& w, std::vector<IrradianceRecord>& records) {
  for (;;) {
    auto m = w.next([](const v1::SchedulerMessage& m) { return m.has_records() || m.has_lease(); });
    ASSERT_TRUE(m);
    if (m->has_lease()) return;
    auto batch = deserialize_batch({reinterpret_cast<const std::uint8_t*>(m->records().records().data()),
                                    m->records().records().size()});
    ASSERT_TRUE(batch) << batch.error().message;
    EXPECT_LE(batch->size(), 32768u);
    records.insert(records.end(), batch->begin(), batch->end());
  }
}

/// What a worker that connects now and asks for one tile is sent before its lease.
std::vector<IrradianceRecord> cache_sent_to_a_new_worker(InProcessFarm& farm) {
  FakeWorker w(farm, "w");
  w.request(1);
  std::vector<IrradianceRecord> received;
  receive_batches_until_lease(w, received);  // its failures are the test's
  return received;
}

TEST(FarmService, CacheSeedStartsTheJobsCache) {
  InProcessFarm farm(test_dir());
  const std::string scene = farm.upload(kSmallScene);
  const std::vector<IrradianceRecord> records = records_along_x(70'000);
  const std::string seed_sha = upload_cache_file(farm, records);
  v1::JobSpec spec = small_job(scene, 32, 1, 4);
  spec.mutable_settings()->set_method(v1::METHOD_IC);
  spec.set_cache_mode(v1::CACHE_MODE_NONE);
  spec.mutable_cache_seed()->set_path("office.amb");
  spec.mutable_cache_seed()->set_sha256(seed_sha);

  v1::JobSpec bad = spec;
  bad.mutable_cache_seed()->set_sha256(std::string(64, 'b'));
  auto status = submit_error(farm, bad);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_NE(status.error_message().find("cache_seed \"office.amb\""), std::string::npos) << status.error_message();
  bad.mutable_cache_seed()->set_sha256(scene);  // a scene file is not a cache file
  status = submit_error(farm, bad);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find("cache_seed: office.amb"), std::string::npos) << status.error_message();
  bad = spec;
  bad.mutable_settings()->set_method(v1::METHOD_PATH);
  status = submit_error(farm, bad);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find("cache_seed"), std::string::npos) << status.error_message();

  std::string id;
  ASSERT_TRUE(farm.submit(spec, &id).ok());
  EXPECT_EQ(farm.job(id).cache_records(), records.size());
  const std::vector<IrradianceRecord> received = cache_sent_to_a_new_worker(farm);
  EXPECT_EQ(received.size(), records.size());
  bool ordered = true;
  for (std::size_t k = 1; k < received.size(); ++k) ordered = ordered && received[k].position.x > received[k - 1].position.x;
  EXPECT_TRUE(ordered);

}

// A store written by a build of another record format holds batches this build refuses:
// a resumed job leaves them out of its cache, so that no worker is sent one.
TEST(FarmService, AStoredCacheBatchOfAnotherFormatIsLeftOutWhenAJobResumes) {
  const auto dir = test_dir();
  const std::vector<IrradianceRecord> records = records_along_x(100);
  std::string id;
  {
    InProcessFarm farm(dir);
    v1::JobSpec spec = small_job(farm.upload(kSmallScene), 32, 1, 4);
    spec.mutable_settings()->set_method(v1::METHOD_IC);
    spec.set_cache_mode(v1::CACHE_MODE_NONE);
    spec.mutable_cache_seed()->set_path("office.amb");
    spec.mutable_cache_seed()->set_sha256(upload_cache_file(farm, records));
    ASSERT_TRUE(farm.submit(spec, &id).ok());
    farm.stop();
  }
  {
    auto store = server::JobStore::open(dir / "store");
    ASSERT_TRUE(store) << store.error().message;
    std::vector<std::uint8_t> old = serialize_batch(records_along_x(7));
    old[4] = 1;  // format version 1
    ASSERT_TRUE((*store)->append_cache_batch(id, old, 7));
  }
  InProcessFarm farm(dir);
  EXPECT_EQ(farm.job(id).cache_records(), records.size());
  const std::vector<IrradianceRecord> received = cache_sent_to_a_new_worker(farm);
  EXPECT_EQ(received.size(), records.size());
}

// A worker is told of at most two unfinished jobs ahead of their leases (`prepare`); a
// third job comes with its first lease, and its cache's batches follow that lease. The
// lease says how many follow, so that the worker merges the whole cache before it renders.
TEST(FarmService, ALeaseThatIntroducesAJobSaysHowManyCacheBatchesFollowIt) {
  InProcessFarm farm(test_dir());
  const std::string scene = farm.upload(kSmallScene);
  const std::vector<IrradianceRecord> records = records_along_x(40'000);  // two batches of at most 32,768
  const std::string seed_sha = upload_cache_file(farm, records);
  FakeWorker other(farm, "other"), w(farm, "w");
  std::string first, second, third;
  ASSERT_TRUE(farm.submit(small_job(scene, 32, 1, 1), &first).ok());
  ASSERT_TRUE(farm.submit(small_job(scene, 32, 1, 1), &second).ok());
  v1::JobSpec seeded = small_job(scene, 32, 1, 1);
  seeded.mutable_settings()->set_method(v1::METHOD_IC);
  seeded.set_cache_mode(v1::CACHE_MODE_NONE);
  seeded.mutable_cache_seed()->set_path("office.amb");
  seeded.mutable_cache_seed()->set_sha256(seed_sha);
  ASSERT_TRUE(farm.submit(seeded, &third).ok());
  other.request(2);  // the first two jobs' tiles
  auto a = other.lease(), b = other.lease();
  ASSERT_TRUE(a && b);
  ASSERT_EQ(a->job_id() + b->job_id(), first + second);
  // The third job planned first: an idle worker with nothing pending takes the lease that
  // `other` holds and has not begun (the second job's), which under load it once did.
  for (int k = 0; k < 2000 && farm.job(third).tiles() == 0; ++k) std::this_thread::sleep_for(5ms);
  ASSERT_GT(farm.job(third).tiles(), 0u);
  w.request(1);
  auto lease = w.lease();
  ASSERT_TRUE(lease);
  EXPECT_EQ(lease->job_id(), third);
  ASSERT_TRUE(lease->has_job());
  std::uint32_t batches = 0;
  std::size_t received = 0;
  while (received < records.size()) {
    auto m = w.next([](const v1::SchedulerMessage& m) { return m.has_records(); });
    ASSERT_TRUE(m) << received << " of " << records.size() << " records";
    ASSERT_EQ(m->records().job_id(), third);
    ++batches;
    auto batch = deserialize_batch({reinterpret_cast<const std::uint8_t*>(m->records().records().data()),
                                    m->records().records().size()});
    ASSERT_TRUE(batch) << batch.error().message;
    received += batch->size();
  }
  EXPECT_EQ(received, records.size());
  EXPECT_EQ(batches, 2u);
  EXPECT_EQ(lease->records_follow(), batches);
}

TEST(FarmService, RestartKeepsCommittedTilesAndResumes) {
  const auto dir = test_dir();
  std::string id;
  {
    InProcessFarm farm(dir);
    ASSERT_TRUE(farm.submit(small_job(farm.upload(kSmallScene), 32, 1, 4), &id).ok());
    FakeWorker w(farm, "w");
    w.request(2);
    auto a = w.lease(), b = w.lease();
    ASSERT_TRUE(a && b);
    w.finish(*a, 0.5f);
    w.finish(*b, 0.5f);
    ASSERT_TRUE(eventually([&] { return farm.job(id).tiles_done() == 2; }));
    w.request(1);
    ASSERT_TRUE(w.lease());  // leased, never finished: lost with the scheduler
    w.close();
    farm.stop();
  }
  InProcessFarm farm(dir);
  EXPECT_EQ(farm.job(id).tiles_done(), 2u);
  EXPECT_EQ(farm.job(id).tiles(), 4u);
  FakeWorker w(farm, "w");
  w.request(8);
  std::set<std::uint32_t> rendered;
  for (int k = 0; k < 2; ++k) {
    auto lease = w.lease();
    ASSERT_TRUE(lease);
    rendered.insert(lease->tile_index());
    w.finish(*lease, 0.5f);
  }
  ASSERT_TRUE(eventually([&] { return farm.job(id).state() == v1::JOB_STATE_DONE; }));
  EXPECT_EQ(rendered.size(), 2u);
  EXPECT_EQ(farm.scheduler->counters().leases, 2u);  // only the two tiles not committed
}

/// The uint16 little-endian values of a lease's per-pixel field.
std::vector<std::uint16_t> lease_counts(const std::string& packed) {
  std::vector<std::uint16_t> out(packed.size() / 2);
  for (std::size_t p = 0; p < out.size(); ++p)
    out[p] = std::uint16_t(std::uint8_t(packed[2 * p]) | std::uint8_t(packed[2 * p + 1]) << 8);
  return out;
}

/// `g` for --importance adaptive, 1 to 4 rays per pixel, a first pass of `first_rays`:
/// what the adaptive tests here share.
void set_adaptive(v1::GuidanceSettings& g, std::uint32_t first_rays) {
  g.set_importance(v1::IMPORTANCE_ADAPTIVE);
  g.set_min_rays(1);
  g.set_max_rays(4);
  g.set_adaptive_first_rays(first_rays);
}

// --importance adaptive: the first pass's leases ask for the variance; once every first-
// pass tile is in, the scheduler plans the second pass (more tiles, whose leases carry
// each pixel's first sample); a restarted scheduler keeps both passes' plans and finishes.
TEST(FarmService, AdaptiveJobPlansItsSecondPassOnceTheFirstIsDone) {
  const auto dir = test_dir();
  std::string id;
  std::size_t first_tiles = 4, all_tiles = 0;
  std::vector<v1::TileLease> extra_leases;  // the second pass's, for its rays per pixel
  std::vector<v1::TileLease> every_lease;   // both passes', for their reach counts
  v1::JobSpec job;
  // The first pass's tiles come back at 0.25, 0.5, 0.75, 1: a first pass that is not flat,
  // so that its saliency is not either.
  const auto first_value = [](std::uint32_t tile) { return 0.25f * float(tile + 1); };
  // And cost 1, 4, 7 and 10 rays a sample: the second pass must weigh its noise by them.
  const auto first_cost = [](std::uint32_t tile) { return 1.0f + 3.0f * float(tile); };
  {
    InProcessFarm farm(dir);
    // 128 pixels: an estimate of 64, which the saliency's pyramid needs to see anything.
    v1::JobSpec spec = small_job(farm.upload(kSmallScene), 128, 1, 4);
    v1::GuidanceSettings* g = spec.mutable_settings()->mutable_guidance();
    set_adaptive(*g, 2);
    g->set_fovea_deg(2);
    g->set_task_weight(0.5f);
    g->set_saliency_weight(0.5f);
    g->set_estimate_scale(2);
    g->set_adaptive_budget(3);
    g->set_adaptive_floor(0.25f);  // not the default: the scheduler's plan must take it
    g->add_task_patterns("ball");  // so that the reach counts are not the same everywhere
    job = spec;
    ASSERT_TRUE(farm.submit(spec, &id).ok());
    FakeWorker w(farm, "w");
    for (std::size_t k = 0; k < first_tiles; ++k) {
      w.request(1);
      auto lease = w.lease();
      ASSERT_TRUE(lease);
      EXPECT_LT(lease->tile_index(), first_tiles);
      EXPECT_TRUE(lease->variance());
      EXPECT_TRUE(lease->first_sample().empty());
      EXPECT_FALSE(lease->rays_per_pixel().empty());
      every_lease.push_back(*lease);
      w.finish(*lease, first_value(lease->tile_index()), first_cost(lease->tile_index()));
    }
    ASSERT_TRUE(eventually([&] { return farm.job(id).tiles() > first_tiles; })) << farm.job(id).tiles();
    all_tiles = farm.job(id).tiles();
    w.request(1);
    auto second = w.lease();
    ASSERT_TRUE(second);
    EXPECT_GE(second->tile_index(), first_tiles);
    EXPECT_FALSE(second->variance());
    const std::size_t pixels = std::size_t(second->rect().x1() - second->rect().x0()) *
                               std::size_t(second->rect().y1() - second->rect().y0());
    ASSERT_EQ(second->first_sample().size(), pixels * 2);
    for (std::size_t p = 0; p < pixels; ++p)  // after the first pass's 2 rays (uint16 LE)
      ASSERT_EQ(std::uint8_t(second->first_sample()[2 * p]) | std::uint8_t(second->first_sample()[2 * p + 1]) << 8,
                2);
    extra_leases.push_back(*second);
    every_lease.push_back(*second);
    w.finish(*second, 0.25f);
    ASSERT_TRUE(eventually([&] { return farm.job(id).tiles_done() == first_tiles + 1; }));
    w.close();
    farm.stop();
  }
  InProcessFarm farm(dir);
  EXPECT_EQ(farm.job(id).tiles(), all_tiles);
  EXPECT_EQ(farm.job(id).tiles_done(), first_tiles + 1);
  FakeWorker w(farm, "w");
  for (std::size_t k = first_tiles + 1; k < all_tiles; ++k) {
    w.request(1);
    auto lease = w.lease();
    ASSERT_TRUE(lease);
    EXPECT_GE(lease->tile_index(), first_tiles + 0);
    extra_leases.push_back(*lease);
    every_lease.push_back(*lease);
    w.finish(*lease, 0.25f);
  }
  ASSERT_TRUE(eventually([&] { return farm.job(id).state() == v1::JOB_STATE_DONE; }));
  // Every pixel: the first pass's value from 2 rays and the second's 0.25 from its n,
  // merged by their rays; the first pass's where the second gave none.
  auto image = fetched_frame(farm, id, dir, "adaptive.exr");
  ASSERT_TRUE(image) << image.error().message;
  Image first(image->width, image->height);
  ScalarMap first_variance(image->width, image->height);  // the fake's: its value again
  ScalarMap first_costs(image->width, image->height);
  for (const v1::TileLease& l : every_lease) {
    if (l.tile_index() >= first_tiles) continue;
    for (int y = l.rect().y0(); y < l.rect().y1(); ++y)
      for (int x = l.rect().x0(); x < l.rect().x1(); ++x) {
        first.set(x, y, Rgb(first_value(l.tile_index())));
        first_variance.at(x, y) = first_value(l.tile_index());
        first_costs.at(x, y) = first_cost(l.tile_index());
      }
  }
  std::vector<float> expected(std::size_t(image->width) * std::size_t(image->height));
  for (std::size_t p = 0; p < expected.size(); ++p) expected[p] = first.rgb[3 * p];
  for (const v1::TileLease& l : extra_leases) {
    std::size_t k = 0;
    for (int y = l.rect().y0(); y < l.rect().y1(); ++y)
      for (int x = l.rect().x0(); x < l.rect().x1(); ++x, k += 2) {
        const float n2 = float(std::uint8_t(l.rays_per_pixel()[k]) | std::uint8_t(l.rays_per_pixel()[k + 1]) << 8);
        const float v1 = first.at(x, y).r;
        if (n2 > 0) expected[std::size_t(y) * std::size_t(image->width) + std::size_t(x)] = (v1 * 2 + 0.25f * n2) / (2 + n2);
      }
  }
  std::size_t differ = 0, merged = 0;
  for (std::size_t p = 0; p < expected.size(); ++p) {
    differ += image->rgb[3 * p] != expected[p];
    merged += expected[p] != first.rgb[3 * p];
  }
  EXPECT_EQ(differ, 0u);
  EXPECT_GT(merged, 0u);

  // Both passes' leases carry what rod render's passes use: the reach counts (the first
  // pass's the task map's rays, plan_guidance's maps.reach, the second pass's the whole
  // importance's, the saliency made from the first pass: the four tiles' values), and the
  // second pass's rays, planned from the first pass's variance and cost.
  auto settings = farm::check_job_spec(job);
  ASSERT_TRUE(settings) << settings.error().message;
  const auto scene_file = dir / "small.rad";
  write_text(scene_file, kSmallScene);
  std::vector<std::filesystem::path> files = {scene_file};
  auto description = load_scene_files(files, LoadOptions{});
  ASSERT_TRUE(description);
  auto scene = Scene::build(*description);
  ASSERT_TRUE(scene);
  auto view = farm::frame_view(job, 0);
  ASSERT_TRUE(view);
  const ImageSize size = farm::frame_size(*settings, *view);
  RenderSettings render = settings->render;
  render.threads = 1;
  auto maps = plan_guidance(**scene, *description, *view, size, render, settings->guidance);
  ASSERT_TRUE(maps) << maps.error().message;
  const std::vector<std::uint16_t> first_reach = maps->reach.counts;
  GuidanceMaps equal_costs = *maps, default_floor = *maps;
  ASSERT_TRUE(plan_adaptive_pass(*maps, first, first_variance, first_costs, settings->guidance));
  ASSERT_TRUE(plan_adaptive_pass(equal_costs, first, first_variance, ScalarMap{}, settings->guidance));
  EXPECT_NE(maps->extra.counts, equal_costs.extra.counts) << "the costs changed no pixel's rays";
  GuidanceSettings floor0 = settings->guidance;
  floor0.adaptive_floor = 0;
  ASSERT_TRUE(plan_adaptive_pass(default_floor, first, first_variance, first_costs, floor0));
  EXPECT_NE(maps->extra.counts, default_floor.extra.counts) << "the floor changed no pixel's rays";
  std::size_t extra_checked = 0;
  for (const v1::TileLease& l : extra_leases) {
    const auto rays = lease_counts(l.rays_per_pixel());
    std::size_t k = 0;
    for (int y = l.rect().y0(); y < l.rect().y1(); ++y)
      for (int x = l.rect().x0(); x < l.rect().x1(); ++x, ++k, ++extra_checked)
        ASSERT_EQ(rays.at(k), maps->extra.counts[std::size_t(y) * std::size_t(size.x) + std::size_t(x)])
            << "tile " << l.tile_index() << " pixel " << x << "," << y;
  }
  EXPECT_GT(extra_checked, 0u);
  const std::vector<std::uint16_t>& second_reach = maps->reach.counts;
  ASSERT_EQ(first_reach.size(), std::size_t(size.x) * std::size_t(size.y));
  ASSERT_EQ(second_reach.size(), first_reach.size());
  EXPECT_NE(second_reach, first_reach) << "the saliency changed no reach count: the passes not told apart";
  ASSERT_EQ(every_lease.size(), all_tiles);
  std::size_t checked = 0;
  std::set<std::uint16_t> seen;
  for (const v1::TileLease& l : every_lease) {
    const auto reach = lease_counts(l.reach_counts());
    const auto& expected = l.tile_index() < first_tiles ? first_reach : second_reach;
    ASSERT_EQ(reach.size(), std::size_t(l.rect().x1() - l.rect().x0()) * std::size_t(l.rect().y1() - l.rect().y0()))
        << "tile " << l.tile_index();
    std::size_t k = 0;
    for (int y = l.rect().y0(); y < l.rect().y1(); ++y)
      for (int x = l.rect().x0(); x < l.rect().x1(); ++x, ++k) {
        ASSERT_EQ(reach[k], expected[std::size_t(y) * std::size_t(size.x) + std::size_t(x)])
            << "tile " << l.tile_index() << " pixel " << x << "," << y;
        ++checked;
        seen.insert(reach[k]);
      }
  }
  EXPECT_GT(checked, 0u);
  EXPECT_GT(seen.size(), 1u) << "every reach count the same: nothing told apart";
}

// A first-pass result needs its cost as much as its variance (protocol 6): one without is
// the worker's fault, a failed attempt that names what is missing.
TEST(FarmService, AdaptiveFirstPassResultWithoutItsCostIsRefused) {
  server::SchedulerOptions options;
  options.max_tile_failures = 1;
  options.max_worker_failures = 100;
  InProcessFarm farm(test_dir(), options);
  v1::JobSpec spec = small_job(farm.upload(kSmallScene), 32, 1, 1);
  v1::GuidanceSettings* g = spec.mutable_settings()->mutable_guidance();
  set_adaptive(*g, 1);
  g->set_adaptive_budget(2);
  std::string id;
  ASSERT_TRUE(farm.submit(spec, &id).ok());
  FakeWorker w(farm, "w");
  auto lease = w.take();
  ASSERT_TRUE(lease);
  ASSERT_TRUE(lease->variance());
  const std::size_t pixels = std::size_t(lease->rect().x1() - lease->rect().x0()) *
                             std::size_t(lease->rect().y1() - lease->rect().y0());
  v1::WorkerMessage m;
  m.mutable_result()->set_lease_id(lease->lease_id());
  m.mutable_result()->set_rgb(std::string(pixels * 3 * sizeof(float), '\0'));
  m.mutable_result()->set_variance(std::string(pixels * sizeof(float), '\0'));
  w.send(m);
  ASSERT_TRUE(eventually([&] { return farm.job(id).state() == v1::JOB_STATE_FAILED; }));
  const std::string error = farm.job(id).error();
  const std::string floats = std::to_string(pixels * sizeof(float));
  EXPECT_NE(error.find(floats + " of variance and 0 of cost, expected " +
                       std::to_string(pixels * 3 * sizeof(float)) + ", " + floats + " and " + floats),
            std::string::npos)
      << error;
}

TEST(FarmService, RealWorkerRendersTheSameImageAsALocalRender) {
  const auto dir = test_dir();
  InProcessFarm farm(dir);
  v1::JobSpec spec = small_job(farm.upload(kSmallScene), 40, 4, 6);
  std::string id;
  ASSERT_TRUE(farm.submit(spec, &id).ok());
  std::atomic<bool> stop{false};
  worker::WorkerConfig config;
  config.scheduler.address = farm.address();
  config.worker_id = "real";
  config.threads = 2;
  config.cache_dir = dir / "worker";
  std::thread worker([&] { worker::run_worker(config, stop); });
  const bool done = eventually([&] { return farm.job(id).state() == v1::JOB_STATE_DONE; }, 60s);
  stop = true;
  worker.join();
  ASSERT_TRUE(done);
  auto files = farm.fetch(id);
  ASSERT_TRUE(files.count("frame_0001.exr") && files.count("frame_0001.png") && files.count("stats.json"));
  const auto exr = dir / "farm.exr";
  std::ofstream(exr, std::ios::binary) << files["frame_0001.exr"];
  auto farm_image = read_image(exr);
  ASSERT_TRUE(farm_image);

  // The same render in this process, through librod, in one piece.
  auto settings = farm::check_job_spec(spec);
  ASSERT_TRUE(settings);
  const auto scene_file = dir / "small.rad";
  write_text(scene_file, kSmallScene);
  LoadOptions load;
  std::vector<std::filesystem::path> files_in = {scene_file};
  auto description = load_scene_files(files_in, load);
  ASSERT_TRUE(description);
  auto scene = Scene::build(*description);
  ASSERT_TRUE(scene);
  auto view = farm::frame_view(spec, 0);
  ASSERT_TRUE(view);
  RenderSettings render = settings->render;
  render.frame = 1;
  RenderStats stats;
  auto local = render_image(**scene, *view, farm::frame_size(*settings, *view), render, stats);
  ASSERT_TRUE(local);
  ASSERT_EQ(local->rgb.size(), farm_image->rgb.size());
  std::size_t differ = 0;
  for (std::size_t i = 0; i < local->rgb.size(); ++i) differ += local->rgb[i] != farm_image->rgb[i];
  EXPECT_EQ(differ, 0u) << "values that differ from the local render";
}


// A worker renders an adaptive lease's pixels with the reach its reach counts give, not
// its rays': one ray counted as max_rays looks up the cache with -aa, and so renders what
// one ray renders with --selective-aa off, bit for bit; without the counts, one ray of
// four reaches farther (fallback) and renders otherwise. (A whole frame in one tile, on
// one worker, from an empty cache each time.)
TEST(FarmService, WorkerTilesReachByTheLeasesReachCounts) {
  const auto dir = test_dir();
  const auto scene_file = dir / "small.rad";
  write_text(scene_file, kSmallScene);
  const std::string_view text = kSmallScene;
  const std::string sha = farm::sha256_hex({reinterpret_cast<const std::uint8_t*>(text.data()), text.size()});
  const int size = 40;
  auto render = [&](v1::SelectiveAccuracy aa, std::uint16_t reach) -> Expected<worker::TileOutput> {
    v1::JobSpec spec = small_job(sha, size, 1, 1);
    v1::RenderSettings* rs = spec.mutable_settings();
    rs->set_method(v1::METHOD_IC);
    rs->mutable_ic()->set_ambient_bounces(1);
    rs->mutable_ic()->set_accuracy(0.2f);
    rs->mutable_ic()->set_divisions(32);
    rs->mutable_ic()->set_resolution(32);
    v1::GuidanceSettings* g = rs->mutable_guidance();
    set_adaptive(*g, 1);
    g->set_task_weight(0.5f);
    g->set_saliency_weight(0.5f);
    g->set_estimate_scale(2);
    g->set_selective_accuracy(aa);
    static int n = 0;
    worker::TileRenderer renderer(dir / fmt::format("worker{}", n++), 1,
                                  [&](const std::string&) -> Expected<std::filesystem::path> { return scene_file; });
    v1::JobForWorker job;
    job.set_job_id("j");
    *job.mutable_spec() = spec;
    if (auto ok = renderer.add_job(job); !ok) return unexpected(ok.error());
    v1::TileLease lease;
    lease.set_lease_id(1);
    lease.set_job_id("j");
    lease.set_width(size);
    lease.set_height(size);
    const PixelRect rect{0, 0, size, size};
    lease.mutable_rect()->set_x1(size);
    lease.mutable_rect()->set_y1(size);
    const std::vector<std::uint16_t> ones(std::size_t(size) * size, 1), counts(ones.size(), reach);
    lease.set_rays_per_pixel(farm::pack_rect(ones, size, rect));
    if (reach > 0) lease.set_reach_counts(farm::pack_rect(counts, size, rect));
    if (reach == 9999) lease.set_reach_counts(lease.reach_counts().substr(0, 10));  // too short
    return renderer.render(lease);
  };
  auto off = render(v1::SELECTIVE_ACCURACY_OFF, 0);
  auto counted = render(v1::SELECTIVE_ACCURACY_FALLBACK, 4);
  auto uncounted = render(v1::SELECTIVE_ACCURACY_FALLBACK, 0);
  ASSERT_TRUE(off && counted && uncounted) << (off ? counted ? uncounted.error().message : counted.error().message
                                                   : off.error().message);
  ASSERT_GT(off->records.size(), 20u);
  EXPECT_EQ(counted->records.size(), off->records.size());
  EXPECT_EQ(counted->rgb, off->rgb);
  EXPECT_EQ(counted->stats.ic.far_hits, 0);
  EXPECT_GT(uncounted->stats.ic.far_hits, 0);
  EXPECT_LT(uncounted->records.size(), off->records.size());
  EXPECT_NE(uncounted->rgb, off->rgb);
  // Reach counts for fewer pixels than the tile has: refused, naming the lease.
  const std::uint16_t bad = 9999;  // a marker render() below turns into a short field
  auto short_counts = [&]() -> Expected<worker::TileOutput> { return render(v1::SELECTIVE_ACCURACY_FALLBACK, bad); };
  auto refused = short_counts();
  ASSERT_FALSE(refused);
  EXPECT_EQ(refused.error().code, ErrorCode::invalid_input);
  EXPECT_NE(refused.error().message.find("lease 1"), std::string::npos) << refused.error().message;
}

/// Two real workers on an ic job: each one's records reach the other, through the
/// scheduler (centralised) or directly (distributed), and the scheduler keeps them all.
/// With `first_advertises`, the first worker tells its peers that address instead of its
/// own: the second worker's batches go there, and none reaches the first directly.
void run_shared_cache_job(v1::CacheMode mode, const worker::WorkerConfig& peer_tls = {},
                          const std::string& first_advertises = {}) {
  const auto dir = test_dir();
  // No duplicates of slow tiles: a duplicate that loses makes records the job never
  // keeps (its batch arrives after the job ended), which would blur the count below.
  server::SchedulerOptions options;
  options.duplicate_slow_tiles = false;
  InProcessFarm farm(dir, options);
  v1::JobSpec spec = small_job(farm.upload(kSmallScene), 48, 1, 16);
  spec.mutable_settings()->set_method(v1::METHOD_IC);
  spec.mutable_settings()->mutable_ic()->set_ambient_bounces(1);
  spec.mutable_settings()->mutable_ic()->set_accuracy(0.1f);
  spec.mutable_settings()->mutable_ic()->set_divisions(64);
  spec.mutable_settings()->mutable_ic()->set_resolution(64);
  spec.set_cache_mode(mode);
  spec.set_ic_buffer(8);
  std::string id;
  ASSERT_TRUE(farm.submit(spec, &id).ok());
  std::atomic<bool> stop{false};
  std::vector<std::thread> workers;
  for (int k = 0; k < 2; ++k) {
    worker::WorkerConfig config;
    config.scheduler.address = farm.address();
    config.worker_id = fmt::format("w{}", k);
    config.threads = 1;
    config.cache_dir = dir / fmt::format("cache{}", k);
    config.stats_file = dir / fmt::format("w{}.json", k);
    if (!peer_tls.peer_tls_cert.empty()) {
      config.peer_listen = "localhost:0";  // the certificate's name
      config.peer_tls_cert = peer_tls.peer_tls_cert;
      config.peer_tls_key = peer_tls.peer_tls_key;
      config.peer_tls_ca = peer_tls.peer_tls_ca;
    }
    if (k == 0) config.peer_advertise = first_advertises;
    workers.emplace_back([config, &stop] { worker::run_worker(config, stop); });
  }
  const bool done = eventually([&] { return farm.job(id).state() == v1::JOB_STATE_DONE; }, 120s);
  stop = true;
  for (auto& w : workers) w.join();
  ASSERT_TRUE(done);
  std::uint64_t made = 0, shared_in = 0;
  nlohmann::json stats[2];
  for (int k = 0; k < 2; ++k) {
    std::ifstream in(dir / fmt::format("w{}.json", k));
    stats[k] = nlohmann::json::parse(in);
    made += stats[k]["records_made"].get<std::uint64_t>();
    shared_in += mode == v1::CACHE_MODE_DISTRIBUTED ? stats[k]["peers"]["records_new"].get<std::uint64_t>()
                                                    : stats[k]["scheduler"]["records_new"].get<std::uint64_t>();
  }
  EXPECT_GT(made, 0u);
  EXPECT_GT(shared_in, 0u) << "no record reached the other worker";
  if (mode == v1::CACHE_MODE_DISTRIBUTED && first_advertises.empty()) {
    EXPECT_EQ(stats[0]["peers"]["send_failures"], 0);
    EXPECT_EQ(stats[1]["peers"]["send_failures"], 0);
  } else if (mode == v1::CACHE_MODE_DISTRIBUTED) {
    EXPECT_GT(stats[1]["peers"]["send_failures"].get<std::uint64_t>(), 0u) << "the second sent elsewhere";
    EXPECT_EQ(stats[0]["peers"]["batches_received"], 0) << "a batch reached the first at its own address";
    EXPECT_GT(stats[1]["peers"]["records_new"].get<std::uint64_t>(), 0u);
  }
  // The scheduler holds every record the workers made: the last buffers too (the lease of
  // a frame's last tile and an idle worker's FlushRecords say send them).
  EXPECT_TRUE(eventually([&] { return farm.job(id).cache_records() == made; }))
      << farm.job(id).cache_records() << " of " << made;
}

TEST(FarmService, CentralisedModeSharesRecordsBetweenRealWorkers) {
  run_shared_cache_job(v1::CACHE_MODE_CENTRALISED);
}

TEST(FarmService, DistributedModeSharesRecordsDirectlyBetweenWorkers) {
  run_shared_cache_job(v1::CACHE_MODE_DISTRIBUTED);
}

// Peers send to the address a worker advertises, not to where it listens: here one where
// nothing listens (port 1), so the second worker's batches fail and none of them reaches
// the first; the job still ends with every record kept by the scheduler.
TEST(FarmService, DistributedPeersSendToTheAdvertisedAddress) {
  run_shared_cache_job(v1::CACHE_MODE_DISTRIBUTED, {}, "127.0.0.1:1");
}

// The peer links with TLS: each worker serves CachePeerService with a certificate for
// localhost and checks its peers against the same (self-signed) CA.
TEST(FarmService, DistributedModeOverTlsPeerLinks) {
  const auto dir = temp_dir("FarmService-DistributedModeOverTlsPeerLinks-certs");  // test_dir() is the job's
  if (!make_localhost_certificate(dir)) GTEST_SKIP() << "no openssl tool to make a certificate";
  worker::WorkerConfig tls;
  tls.peer_tls_cert = (dir / "cert.pem").string();
  tls.peer_tls_key = (dir / "key.pem").string();
  tls.peer_tls_ca = tls.peer_tls_cert;
  run_shared_cache_job(v1::CACHE_MODE_DISTRIBUTED, tls);
}

// A plain client cannot send to a TLS peer service: the handshake fails.
TEST(FarmService, TlsPeerServiceRefusesAPlainClient) {
  const auto dir = test_dir();
  if (!make_localhost_certificate(dir)) GTEST_SKIP() << "no openssl tool to make a certificate";
  auto merge = [](const std::string&, std::vector<IrradianceRecord> r) { return r.size(); };
  auto server = worker::CachePeers::start("localhost:0", "", "a", merge,
                                          {(dir / "cert.pem").string(), (dir / "key.pem").string(), ""});
  ASSERT_TRUE(server) << server.error().message;
  auto plain = worker::CachePeers::start("localhost:0", "", "b", merge);  // no CA: plain TCP
  ASSERT_TRUE(plain);
  auto checked = worker::CachePeers::start("localhost:0", "", "c", merge, {"", "", (dir / "cert.pem").string()});
  ASSERT_TRUE(checked);
  IrradianceRecord r;
  r.normal = Vec3f(0, 0, 1);
  r.radius = 1;
  const auto bytes = serialize_batch(std::vector<IrradianceRecord>{r});
  for (auto* sender : {plain->get(), checked->get()}) {
    sender->set_peers("j1", {(*server)->address()});
    sender->broadcast("j1", std::string(bytes.begin(), bytes.end()), 1);
  }
  EXPECT_TRUE(eventually([&] { return (*plain)->counters().send_failures.load() > 0; }));
  EXPECT_TRUE(eventually([&] { return (*checked)->counters().batches_sent.load() == 1; }));
  EXPECT_TRUE(eventually([&] { return (*server)->counters().records_received.load() == 1; }));
  EXPECT_EQ((*plain)->counters().batches_sent.load(), 0u);
  // A half-given pair is refused, naming the worker's option.
  auto half = worker::CachePeers::start("localhost:0", "", "d", merge, {(dir / "cert.pem").string(), "", ""});
  ASSERT_FALSE(half);
  EXPECT_NE(half.error().message.find("--peer-tls-cert"), std::string::npos) << half.error().message;
}


TEST(FarmService, TlsWithTokenServesOnlyClientsThatTrustItsCertificate) {
  const auto dir = test_dir();
  if (!make_localhost_certificate(dir)) GTEST_SKIP() << "no openssl tool to make a certificate";
  server::SchedulerOptions options;
  server::ServerConfig config;
  config.token = "t0ken";
  config.tls_cert = (dir / "cert.pem").string();
  config.tls_key = (dir / "key.pem").string();
  auto store = server::JobStore::open(dir / "store");
  ASSERT_TRUE(store);
  auto scheduler = server::Scheduler::open(**store, options, dir / "store" / "work");
  ASSERT_TRUE(scheduler);
  config.address = "127.0.0.1:0";
  auto server = server::FarmServer::start(**scheduler, **store, config);
  ASSERT_TRUE(server) << server.error().message;
  const std::string address = fmt::format("localhost:{}", (*server)->port());
  auto list = [&](const farm::ChannelOptions& o) {
    auto channel = farm::make_channel(o);
    EXPECT_TRUE(channel);
    auto stub = v1::RenderService::NewStub(*channel);
    grpc::ClientContext c;
    farm::prepare_call(c, o, 5s);
    v1::ListJobsRequest request;
    v1::ListJobsResponse response;
    return stub->ListJobs(&c, request, &response);
  };
  farm::ChannelOptions good{address, "t0ken", (dir / "cert.pem").string()};
  EXPECT_TRUE(list(good).ok()) << list(good).error_message();
  farm::ChannelOptions no_token{address, "", (dir / "cert.pem").string()};
  EXPECT_EQ(list(no_token).error_code(), grpc::StatusCode::UNAUTHENTICATED);
  farm::ChannelOptions plain{address, "t0ken", ""};  // no TLS: the handshake fails
  EXPECT_EQ(list(plain).error_code(), grpc::StatusCode::UNAVAILABLE);
  farm::ChannelOptions missing_ca{address, "t0ken", (dir / "none.pem").string()};
  EXPECT_FALSE(farm::make_channel(missing_ca));
}


TEST(FarmService, WatchStreamsStateTilesAndFramesToTheEnd) {
  InProcessFarm farm(test_dir());
  std::string id;
  ASSERT_TRUE(farm.submit(small_job(farm.upload(kSmallScene), 32, 1, 3), &id).ok());
  ASSERT_TRUE(eventually([&] { return farm.job(id).tiles() == 3; }));
  FakeWorker w(farm, "w");
  w.request(1);
  auto first = w.lease();
  ASSERT_TRUE(first);
  w.finish(*first, 1.0f);
  ASSERT_TRUE(eventually([&] { return farm.job(id).tiles_done() == 1; }));
  // A watcher that joins now first gets the state so far, then the live events.
  std::vector<v1::JobEvent> events;
  grpc::Status watch_status;
  std::atomic<bool> subscribed{false};
  std::thread watcher([&] {
    auto stub = v1::RenderService::NewStub(farm.channel);
    grpc::ClientContext c;
    farm.prepare(c, 30s);
    v1::WatchJobRequest request;
    request.set_job_id(id);
    request.set_previews(true);
    auto reader = stub->WatchJob(&c, request);
    v1::JobEvent e;
    while (reader->Read(&e)) {
      events.push_back(e);
      subscribed = true;  // the first event is sent once the watcher is subscribed
    }
    watch_status = reader->Finish();
  });
  ASSERT_TRUE(eventually([&] { return subscribed.load(); }));
  w.request(2);
  for (int k = 0; k < 2; ++k) {
    auto lease = w.lease();
    ASSERT_TRUE(lease);
    w.finish(*lease, 1.0f);
  }
  watcher.join();
  ASSERT_TRUE(watch_status.ok()) << watch_status.error_message();
  ASSERT_FALSE(events.empty());
  EXPECT_TRUE(events.front().has_status());
  std::set<std::uint32_t> tiles;
  int frames = 0;
  std::size_t previews = 0;
  for (const auto& e : events) {
    if (e.has_tile()) {
      tiles.insert(e.tile().tile_index());
      EXPECT_EQ(e.tile().frame_tiles(), 3u);
      previews += e.tile().preview_rgb8().size();
    }
    frames += e.has_frame();
  }
  EXPECT_EQ(tiles.size(), 3u);
  EXPECT_EQ(frames, 1);
  EXPECT_GT(previews, 0u);  // the live tiles came with their pixels
  ASSERT_TRUE(events.back().has_status());
  EXPECT_EQ(events.back().status().state(), v1::JOB_STATE_DONE);
  EXPECT_EQ(events.back().status().tiles_done(), 3u);
  // GetJob and ListJobs agree.
  auto stub = v1::RenderService::NewStub(farm.channel);
  grpc::ClientContext c;
  farm.prepare(c);
  v1::ListJobsRequest list;
  v1::ListJobsResponse jobs;
  ASSERT_TRUE(stub->ListJobs(&c, list, &jobs).ok());
  ASSERT_EQ(jobs.jobs_size(), 1);
  EXPECT_EQ(jobs.jobs(0).job_id(), id);
  EXPECT_EQ(jobs.jobs(0).state(), v1::JOB_STATE_DONE);
}

TEST(FarmService, HealthCheckingAnswersServing) {
  InProcessFarm farm(test_dir());
  // grpc.health.v1.Health/Check by its wire form: HealthCheckRequest{service: ""} is the
  // two bytes 0a 00; the answer HealthCheckResponse{status: SERVING} is 08 01.
  grpc::GenericStub stub(farm.channel);
  grpc::CompletionQueue queue;
  grpc::ClientContext c;
  c.set_deadline(std::chrono::system_clock::now() + 10s);
  grpc::Slice slice(std::string("\x0a\x00", 2));
  grpc::ByteBuffer request(&slice, 1), response;
  auto call = stub.PrepareUnaryCall(&c, "/grpc.health.v1.Health/Check", request, &queue);
  call->StartCall();
  grpc::Status status;
  call->Finish(&response, &status, reinterpret_cast<void*>(1));
  void* tag = nullptr;
  bool ok = false;
  ASSERT_TRUE(queue.Next(&tag, &ok));
  ASSERT_TRUE(status.ok()) << status.error_message();
  std::vector<grpc::Slice> slices;
  ASSERT_TRUE(response.Dump(&slices).ok());
  std::string bytes;
  for (const auto& s : slices) bytes.append(reinterpret_cast<const char*>(s.begin()), s.size());
  EXPECT_EQ(bytes, std::string("\x08\x01", 2));
  queue.Shutdown();
  while (queue.Next(&tag, &ok)) {
  }
}


TEST(FarmService, AWorkerThatForgotTheJobIsNotCountedAsFailing) {
  server::SchedulerOptions options;
  options.max_tile_failures = 2;
  options.max_worker_failures = 2;
  InProcessFarm farm(test_dir(), options);
  std::string id;
  ASSERT_TRUE(farm.submit(small_job(farm.upload(kSmallScene), 32, 1, 1), &id).ok());
  FakeWorker w(farm, "w");
  for (int k = 0; k < 4; ++k) {  // twice the limits
    w.request(1);
    // The job comes (again, after a job_unknown) as `prepare` before the lease.
    auto prepared = w.next([](const v1::SchedulerMessage& m) { return m.has_prepare(); });
    ASSERT_TRUE(prepared) << k;
    EXPECT_EQ(prepared->prepare().job_id(), id);
    auto lease = w.lease();
    ASSERT_TRUE(lease) << k;
    v1::WorkerMessage m;
    m.mutable_failure()->set_lease_id(lease->lease_id());
    m.mutable_failure()->set_reason("job unknown to this worker");
    m.mutable_failure()->set_job_unknown(true);
    w.send(m);
  }
  w.request(1);
  auto lease = w.lease();
  ASSERT_TRUE(lease);  // not set aside
  w.finish(*lease);
  ASSERT_TRUE(eventually([&] { return farm.job(id).state() == v1::JOB_STATE_DONE; }));
  EXPECT_EQ(farm.scheduler->counters().tile_failures, 0u);
}

TEST(FarmService, AJobWhoseFramesAreAllStoredIsDoneAfterARestart) {
  // A scheduler killed after storing a job's last frame but before the job's state.
  const auto dir = test_dir();
  std::string id;
  {
    InProcessFarm farm(dir);
    const v1::JobSpec spec = small_job(farm.upload(kSmallScene), 32, 1, 1);
    std::string bytes;
    spec.SerializeToString(&bytes);
    auto job = farm.store->create_job({reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size()}, 1.0);
    ASSERT_TRUE(job);
    id = job->id;
    server::StoredFrame frame;
    frame.index = 0;
    frame.width = frame.height = 32;
    frame.tiles = {PixelRect{0, 0, 32, 32}};
    ASSERT_TRUE(farm.store->put_frame_plan(id, frame));
    const std::string sha(64, 'a');
    ASSERT_TRUE(farm.store->set_frame_done(id, 0, sha, sha, 1.0));
    farm.stop();
  }
  InProcessFarm farm(dir);
  EXPECT_EQ(farm.job(id).state(), v1::JOB_STATE_DONE);
  EXPECT_TRUE(farm.scheduler->wait_idle(5s));
}

}  // namespace
}  // namespace rod::test
