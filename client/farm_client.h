#pragma once
/// The client side of a farm: a job from `rod render`'s options (the scene's files as a
/// bundle, the settings, one view per frame), uploading what the scheduler lacks,
/// submitting, watching with a progress bar per frame, and fetching the results.
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <grpcpp/grpcpp.h>

#include "farm/grpc_support.h"
#include "render_job.h"
#include "rod/v1/render_service.grpc.pb.h"

namespace rod::cli {

struct FarmOptions {
  farm::ChannelOptions channel;
  std::string cache = "";      ///< none | centralised | distributed; empty: by method
  std::uint32_t ic_buffer = 0; ///< 0: the scheduler's default
  std::string name;
  /// Adds the farm's options (--server, --token, --tls-ca, --cache, --ic-buffer, --name).
  void add_to(CLI::App& app, bool with_server);
};

/// A file to upload: where it is here, and its path inside the bundle (empty: the -af
/// cache file, JobSpec.cache_seed, which is not part of the bundle).
struct LocalFile {
  std::filesystem::path local;
  std::string bundle_path;
};

/// Loads the scene here (so that bad input is refused before anything is sent), and
/// builds the job: every file the scene read, relative to the working directory. With -af
/// (--method ic) an existing cache file is checked against the scene and the settings as
/// rod render checks it, and becomes the job's cache seed; `ambient_header` is set to the
/// header a saved -af file gets. Errors: the scene's, a file outside the working
/// directory, an unknown --cache, a cache file made for another scene or settings.
[[nodiscard]] Expected<rod::v1::JobSpec> make_job_spec(const RenderOptions& options, const RenderJob& job,
                                                       const FarmOptions& farm, std::vector<LocalFile>& files,
                                                       std::optional<CacheFileHeader>& ambient_header);

class FarmClient {
 public:
  /// The deadline of every call that is not a stream.
  static constexpr std::chrono::seconds kCallDeadline{30};

  [[nodiscard]] static Expected<FarmClient> connect(const farm::ChannelOptions& options);

  /// Uploads the files the scheduler lacks (HasBlobs, then UploadBlobs); returns how many.
  [[nodiscard]] Expected<int> upload(const std::vector<LocalFile>& files, const rod::v1::JobSpec& spec);
  [[nodiscard]] Expected<std::string> submit(const rod::v1::JobSpec& spec);
  /// Follows the job to its end with a progress bar per frame (unless quiet); returns
  /// its last status.
  [[nodiscard]] Expected<rod::v1::JobStatus> watch(const std::string& job_id, bool quiet);
  [[nodiscard]] Expected<rod::v1::JobStatus> status(const std::string& job_id);
  [[nodiscard]] Expected<std::vector<rod::v1::JobStatus>> list(std::uint32_t limit);
  [[nodiscard]] Expected<rod::v1::JobStatus> cancel(const std::string& job_id);
  /// Writes every result file into `dir` (each written beside and renamed when whole);
  /// returns the paths. With `cache_records` also the job's records (cache.rodb).
  [[nodiscard]] Expected<std::vector<std::filesystem::path>> fetch(const std::string& job_id,
                                                                   const std::filesystem::path& dir,
                                                                   bool cache_records = false);

  /// One RenderService call with the deadline and token set: `call(stub, context,
  /// response)` makes it. Errors: the call's status, named by `what`.
  template <typename Response, typename Call>
  Expected<Response> unary(const std::string& what, Call&& call) {
    auto stub = rod::v1::RenderService::NewStub(m_channel);
    grpc::ClientContext context;
    farm::prepare_call(context, m_options, kCallDeadline);
    Response response;
    const grpc::Status status = call(*stub, &context, &response);
    if (!status.ok()) return unexpected(farm::from_status(status, what));
    return response;
  }

 private:
  farm::ChannelOptions m_options;
  std::shared_ptr<grpc::Channel> m_channel;
};

/// "QUEUED", "RUNNING", ... for people.
std::string state_name(rod::v1::JobState state);

}  // namespace rod::cli
