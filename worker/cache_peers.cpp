#include "cache_peers.h"

#include <condition_variable>
#include <deque>
#include <map>
#include <mutex>
#include <thread>

#include <grpcpp/grpcpp.h>

#include "farm/grpc_support.h"
#include "rod/cache/record_io.h"
#include "rod/core/log.h"
#include "rod/v1/cache_peer_service.grpc.pb.h"

namespace rod::worker {
namespace {

namespace v1 = rod::v1;

struct Incoming {
  std::string job_id;
  std::vector<IrradianceRecord> records;
};

struct Outgoing {
  std::string job_id;
  std::shared_ptr<const std::string> batch;
  std::uint32_t count = 0;
};

/// One open ShareRecords stream to a peer.
struct PeerStream {
  std::shared_ptr<grpc::Channel> channel;
  std::unique_ptr<v1::CachePeerService::Stub> stub;
  std::unique_ptr<grpc::ClientContext> context;
  v1::ShareRecordsResponse response;
  std::unique_ptr<grpc::ClientWriter<v1::ShareRecordsRequest>> writer;
};

}  // namespace

struct CachePeers::Impl final : public v1::CachePeerService::Service {
  std::string token, worker_id, advertised, tls_ca;
  MergeRecords merge;
  PeerCounters counters;
  std::unique_ptr<grpc::Server> server;

  std::mutex mutex;
  std::condition_variable ready;
  std::deque<Incoming> incoming;
  std::deque<Outgoing> outgoing;
  std::map<std::string, std::vector<std::string>> peers;  ///< by job
  bool stopping = false;
  std::thread merger, sender;

  grpc::Status ShareRecords(grpc::ServerContext* context, grpc::ServerReader<v1::ShareRecordsRequest>* reader,
                            v1::ShareRecordsResponse* response) override {
    if (auto s = farm::check_token(*context, token); !s.ok()) return s;
    v1::ShareRecordsRequest request;
    while (reader->Read(&request)) {
      const std::string& bytes = request.batch().records();
      auto records = deserialize_batch({reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size()});
      if (!records)
        return {grpc::StatusCode::INVALID_ARGUMENT, "batch from " + request.from_worker() + ": " + records.error().message};
      ++counters.batches_received;
      counters.records_received += records->size();
      counters.bytes_received += bytes.size();
      response->set_records_received(response->records_received() + records->size());
      std::lock_guard lock(mutex);
      incoming.push_back({request.batch().job_id(), std::move(*records)});
      ready.notify_all();
    }
    return grpc::Status::OK;
  }

  void merge_loop() {
    std::unique_lock lock(mutex);
    for (;;) {
      ready.wait(lock, [&] { return stopping || !incoming.empty(); });
      if (incoming.empty()) return;
      Incoming next = std::move(incoming.front());
      incoming.pop_front();
      lock.unlock();
      counters.records_new += merge(next.job_id, std::move(next.records));
      lock.lock();
    }
  }

  void send_loop() {
    std::map<std::string, PeerStream> streams;  // by address; only this thread touches them
    std::unique_lock lock(mutex);
    for (;;) {
      ready.wait(lock, [&] { return stopping || !outgoing.empty(); });
      if (stopping) break;
      Outgoing next = std::move(outgoing.front());
      outgoing.pop_front();
      const std::vector<std::string> targets = peers[next.job_id];
      lock.unlock();
      v1::ShareRecordsRequest request;
      request.set_from_worker(worker_id);
      request.mutable_batch()->set_job_id(next.job_id);
      request.mutable_batch()->set_records(*next.batch);
      request.mutable_batch()->set_count(next.count);
      for (const std::string& address : targets) {
        for (int attempt = 0; attempt < 2; ++attempt) {
          PeerStream& s = streams[address];
          if (!s.writer) {
            auto channel = farm::make_channel({address, token, tls_ca});  // TLS when the farm has a CA
            if (!channel) {
              ++counters.send_failures;
              streams.erase(address);
              break;
            }
            s.channel = *channel;
            s.stub = v1::CachePeerService::NewStub(s.channel);
            s.context = std::make_unique<grpc::ClientContext>();
            // A stalled peer must not hold the sender for ever: the stream ends after
            // a minute (a Write then fails, and the next batch opens a new stream).
            s.context->set_deadline(std::chrono::system_clock::now() + std::chrono::minutes(1));
            if (!token.empty()) s.context->AddMetadata("authorization", "Bearer " + token);
            s.writer = s.stub->ShareRecords(s.context.get(), &s.response);
          }
          if (s.writer->Write(request)) {
            ++counters.batches_sent;
            counters.records_sent += next.count;
            counters.bytes_sent += next.batch->size();
            break;
          }
          ++counters.send_failures;  // the peer went away: a fresh stream once, then give up
          s.context->TryCancel();
          s.writer->Finish();
          streams.erase(address);
        }
      }
      lock.lock();
    }
    lock.unlock();
    for (auto& [address, s] : streams) {
      s.writer->WritesDone();
      s.writer->Finish();
    }
  }
};

CachePeers::CachePeers(std::unique_ptr<Impl> impl) : m_impl(std::move(impl)) {}

CachePeers::~CachePeers() {
  {
    std::lock_guard lock(m_impl->mutex);
    m_impl->stopping = true;
  }
  m_impl->ready.notify_all();
  m_impl->server->Shutdown(std::chrono::system_clock::now() + std::chrono::seconds(1));
  m_impl->sender.join();
  m_impl->merger.join();
}

Expected<std::unique_ptr<CachePeers>> CachePeers::start(const std::string& listen, std::string token,
                                                        std::string worker_id, MergeRecords merge, const Tls& tls) {
  auto credentials = farm::server_credentials(tls.cert, tls.key);
  if (!credentials) return fail(credentials.error().code, "--peer-" + credentials.error().message.substr(2));
  auto impl = std::make_unique<Impl>();
  impl->token = std::move(token);
  impl->worker_id = std::move(worker_id);
  impl->merge = std::move(merge);
  impl->tls_ca = tls.ca;
  grpc::ServerBuilder builder;
  int port = 0;
  builder.AddListeningPort(listen, *credentials, &port);
  builder.SetMaxReceiveMessageSize(64 << 20);
  builder.RegisterService(impl.get());
  impl->server = builder.BuildAndStart();
  if (!impl->server || port == 0) return fail(ErrorCode::io, "--peer-listen " + listen + ": cannot listen there");
  impl->advertised = listen.substr(0, listen.rfind(':')) + ":" + std::to_string(port);
  Impl* p = impl.get();
  impl->merger = std::thread([p] { p->merge_loop(); });
  impl->sender = std::thread([p] { p->send_loop(); });
  return std::unique_ptr<CachePeers>(new CachePeers(std::move(impl)));
}

std::string CachePeers::address() const { return m_impl->advertised; }

void CachePeers::set_peers(const std::string& job_id, std::vector<std::string> peers) {
  std::lock_guard lock(m_impl->mutex);
  m_impl->peers[job_id] = std::move(peers);
}

void CachePeers::broadcast(const std::string& job_id, std::string batch, std::uint32_t count) {
  {
    std::lock_guard lock(m_impl->mutex);
    m_impl->outgoing.push_back({job_id, std::make_shared<const std::string>(std::move(batch)), count});
  }
  m_impl->ready.notify_all();
}

const PeerCounters& CachePeers::counters() const { return m_impl->counters; }

}  // namespace rod::worker
