#include "farm_client.h"

#include <unistd.h>

#include <cstdio>
#include <fstream>
#include <map>

#include <fmt/format.h>

#include "farm/job_settings.h"
#include "farm/sha256.h"
#include "progress_bar.h"
#include "rod/core/log.h"
#include "rod/scene/object_types.h"
#include "rod/scene/scene_loader.h"
#include "rod/v1/blob_service.grpc.pb.h"
#include "rod/v1/render_service.grpc.pb.h"

namespace rod::cli {
namespace {

namespace v1 = rod::v1;
namespace fs = std::filesystem;
constexpr std::size_t kChunkBytes = 1 << 20;

/// `file` relative to `base` when it lies inside it.
std::optional<std::string> inside(const fs::path& file, const fs::path& base) {
  std::error_code ec;
  const fs::path absolute = fs::weakly_canonical(fs::absolute(file, ec), ec);
  const fs::path rel = absolute.lexically_relative(fs::weakly_canonical(base, ec));
  if (rel.empty() || *rel.begin() == "..") return std::nullopt;
  const std::string text = rel.generic_string();
  if (!farm::safe_bundle_path(text)) return std::nullopt;
  return text;
}

}  // namespace

void FarmOptions::add_to(CLI::App& app, bool with_server) {
  if (with_server) {
    app.add_option("--server", channel.address, "scheduler address, host:port")->default_val("127.0.0.1:7878");
    app.add_option("--token", channel.token, "bearer token the scheduler requires");
    app.add_option("--tls-ca", channel.tls_ca, "PEM file of the CA of the scheduler's certificate (TLS)");
  }
  app.add_option("--cache", cache, "ic: how workers share records: none, centralised or distributed")
      ->default_val("");
  app.add_option("--ic-buffer", ic_buffer, "ic: records a worker buffers before it shares them")->default_val(0);
  app.add_option("--name", name, "a label for the job");
}

std::string state_name(v1::JobState state) {
  std::string name = v1::JobState_Name(state);
  if (name.rfind("JOB_STATE_", 0) == 0) name = name.substr(10);
  return name;
}

Expected<v1::JobSpec> make_job_spec(const RenderOptions& options, const RenderJob& job, const FarmOptions& farm_options,
                                    std::vector<LocalFile>& files, std::optional<CacheFileHeader>& ambient_header) {
  if (options.allow_commands)
    return fail(ErrorCode::invalid_input, "--allow-commands: a farm never runs a scene's commands");
  if (options.deterministic)
    return fail(ErrorCode::unsupported, "--ic-deterministic: not offered on the farm");
  // Load here: a scene that does not load is refused before anything is sent.
  LoadOptions load;
  std::vector<fs::path> scene_files(options.scenes.begin(), options.scenes.end());
  auto description = load_scene_files(scene_files, load);
  if (!description) return unexpected(description.error());
  // The workers look for patterns' files beside the scene files only (the bundle), as this
  // load did: one missing here would fail every tile there.
  auto found = for_each_evaluated_pattern(*description, [&](const RadObject& o) -> Expected<void> {
    for (const std::string& name : pattern_file_names(o))
      if (name != "." && !description->pattern_files.count(name))
        return unexpected(object_error(o, fmt::format("file \"{}\" not found below the working directory (a farm "
                                                      "job does not search RAYPATH)", name),
                                       ErrorCode::not_found));
    return {};
  });
  if (!found) return unexpected(found.error());

  v1::JobSpec spec;
  spec.set_name(farm_options.name.empty() ? options.scenes.front() : farm_options.name);
  std::error_code ec;
  const fs::path cwd = fs::current_path(ec);
  std::map<std::string, fs::path> unique;
  auto add = [&](const fs::path& file) -> Expected<std::string> {
    auto rel = inside(file, cwd);
    if (!rel)
      return fail(ErrorCode::invalid_input,
                  fmt::format("{}: outside the working directory {}; a farm job carries only files below it "
                              "(run the command from a folder that holds every scene file)",
                              file.string(), cwd.string()));
    unique.emplace(*rel, file);
    return *rel;
  };
  for (const auto& s : options.scenes) {
    auto rel = add(s);
    if (!rel) return unexpected(rel.error());
    spec.mutable_bundle()->add_scene_files(*rel);
  }
  for (const auto& f : description->files_read)
    if (auto rel = add(f); !rel) return unexpected(rel.error());
  files.clear();
  for (const auto& [rel, local] : unique) {
    auto sha = farm::sha256_file(local);
    if (!sha) return unexpected(sha.error());
    v1::BundleFile* f = spec.mutable_bundle()->add_files();
    f->set_path(rel);
    f->set_sha256(*sha);
    f->set_size(fs::file_size(local, ec));
    files.push_back({local, rel});
  }
  ambient_header.reset();
  if (!options.rp.af.empty() && job.settings.method == Method::ic) {
    if (farm_options.cache == "none")
      return fail(ErrorCode::invalid_input, "-af " + options.rp.af +
                                                ": with --cache none the workers keep their records, so the file "
                                                "could not be extended (use centralised or distributed)");
    auto header = ambient_file_header(*description, scene_files, job.settings.ic);
    if (!header) return unexpected(header.error());
    auto records = load_cache_file(options.rp.af, *header);  // checks scene and settings
    if (records) {
      auto sha = farm::sha256_file(options.rp.af);
      if (!sha) return unexpected(sha.error());
      v1::BundleFile* seed = spec.mutable_cache_seed();
      seed->set_path(fs::path(options.rp.af).filename().string());
      seed->set_sha256(*sha);
      seed->set_size(fs::file_size(options.rp.af, ec));
      files.push_back({options.rp.af, ""});
      logger()->info("{}: {} irradiance records start the job's cache", options.rp.af, records->size());
    } else if (records.error().code != ErrorCode::not_found) {
      return unexpected(records.error());
    }
    ambient_header = std::move(*header);
  } else if (!options.rp.af.empty()) {
    logger()->warn("-af {}: not used by --method path", options.rp.af);
  }

  farm::JobSettings settings;
  settings.render = job.settings;
  settings.guidance = job.guidance;
  settings.x_max = options.rp.x_max;
  settings.y_max = options.rp.y_max;
  settings.pixel_aspect = options.rp.pixel_aspect;
  settings.tiles = options.selective.tiles > 0 ? options.selective.tiles : 64;
  settings.guidance.tiles = settings.tiles;
  settings.exposure = job.write.exposure;
  settings.reinhard = job.write.tonemap == ToneMap::reinhard;
  *spec.mutable_settings() = farm::settings_to_proto(settings);
  for (std::size_t k = 0; k < job.views.size(); ++k) {
    v1::FrameSpec* frame = spec.add_frames();
    frame->set_number(job.frame_numbers[k]);
    frame->set_view(view_string(job.views[k]));
  }
  if (farm_options.cache.empty()) spec.set_cache_mode(v1::CACHE_MODE_UNSPECIFIED);
  else if (farm_options.cache == "none") spec.set_cache_mode(v1::CACHE_MODE_NONE);
  else if (farm_options.cache == "centralised" || farm_options.cache == "centralized")
    spec.set_cache_mode(v1::CACHE_MODE_CENTRALISED);
  else if (farm_options.cache == "distributed") spec.set_cache_mode(v1::CACHE_MODE_DISTRIBUTED);
  else
    return fail(ErrorCode::invalid_input,
                "--cache: \"" + farm_options.cache + "\" is not one of none, centralised, distributed");
  spec.set_ic_buffer(farm_options.ic_buffer);
  // The scheduler checks again; checking here names the option before an upload.
  if (auto ok = farm::check_job_spec(spec); !ok) return unexpected(ok.error());
  return spec;
}

Expected<FarmClient> FarmClient::connect(const farm::ChannelOptions& options) {
  auto channel = farm::make_channel(options);
  if (!channel) return unexpected(channel.error());
  FarmClient client;
  client.m_options = options;
  client.m_channel = *channel;
  return client;
}

Expected<int> FarmClient::upload(const std::vector<LocalFile>& files, const v1::JobSpec& spec) {
  auto stub = v1::BlobService::NewStub(m_channel);
  std::map<std::string, fs::path> by_hash;
  for (const auto& f : spec.bundle().files())
    for (const auto& l : files)
      if (l.bundle_path == f.path()) by_hash[f.sha256()] = l.local;
  if (spec.has_cache_seed())
    for (const auto& l : files)
      if (l.bundle_path.empty()) by_hash[spec.cache_seed().sha256()] = l.local;
  // At most 10,000 hashes a call (the scheduler's limit; a full bundle and an -af file
  // are one more).
  constexpr int kHashesPerCall = 10'000;
  v1::HasBlobsResponse missing;
  for (auto it = by_hash.begin(); it != by_hash.end();) {
    v1::HasBlobsRequest has;
    for (; it != by_hash.end() && has.sha256_size() < kHashesPerCall; ++it) has.add_sha256(it->first);
    v1::HasBlobsResponse part;
    grpc::ClientContext context;
    farm::prepare_call(context, m_options, kCallDeadline);
    const auto status = stub->HasBlobs(&context, has, &part);
    if (!status.ok()) return unexpected(farm::from_status(status, m_options.address));
    for (auto& sha : *part.mutable_missing()) missing.add_missing(std::move(sha));
  }
  if (missing.missing().empty()) return 0;
  grpc::ClientContext context;
  farm::prepare_call(context, m_options, std::chrono::minutes(30));
  v1::UploadBlobsResponse reply;
  auto writer = stub->UploadBlobs(&context, &reply);
  for (const auto& sha : missing.missing()) {
    std::ifstream in(by_hash[sha], std::ios::binary);
    if (!in) return fail(ErrorCode::not_found, by_hash[sha].string() + ": cannot open");
    std::string chunk(kChunkBytes, '\0');
    std::uint64_t offset = 0;
    for (;;) {
      in.read(chunk.data(), std::streamsize(chunk.size()));
      const std::size_t n = std::size_t(in.gcount());
      v1::UploadBlobsRequest r;
      r.set_sha256(sha);
      r.set_offset(offset);
      r.set_data(chunk.substr(0, n));
      r.set_last(!in);
      offset += n;
      if (!writer->Write(r)) break;
      if (!in) break;
    }
  }
  writer->WritesDone();
  const auto status = writer->Finish();
  if (!status.ok()) return unexpected(farm::from_status(status, m_options.address + ": upload"));
  return int(reply.stored());
}

Expected<std::string> FarmClient::submit(const v1::JobSpec& spec) {
  v1::SubmitJobRequest request;
  *request.mutable_spec() = spec;
  auto response = unary<v1::SubmitJobResponse>("submit", [&](auto& stub, auto* context, auto* out) {
    return stub.SubmitJob(context, request, out);
  });
  if (!response) return unexpected(response.error());
  return response->job_id();
}

Expected<v1::JobStatus> FarmClient::watch(const std::string& job_id, bool quiet) {
  auto stub = v1::RenderService::NewStub(m_channel);
  grpc::ClientContext context;
  // A watch lasts as long as the job: the deadline is a week, not a call's 30 s.
  farm::prepare_call(context, m_options, std::chrono::hours(24 * 7));
  v1::WatchJobRequest request;
  request.set_job_id(job_id);
  auto reader = stub->WatchJob(&context, request);
  v1::JobEvent event;
  v1::JobStatus last;
  std::map<std::uint32_t, std::pair<std::unique_ptr<ProgressBar>, std::int64_t>> bars;
  while (reader->Read(&event)) {
    if (event.has_status()) {
      last = event.status();
      if (!quiet)
        std::fprintf(stderr, "rod: job %s %s (%u/%u frames)\n", job_id.c_str(), state_name(last.state()).c_str(),
                     last.frames_done(), last.frames());
    } else if (event.has_tile() && !quiet) {
      auto& [bar, done] = bars[event.tile().frame_index()];
      if (!bar) bar = std::make_unique<ProgressBar>(fmt::format("rod: job {} frame {}", job_id, event.tile().frame_index()));
      bar->update(++done, event.tile().frame_tiles());
    } else if (event.has_frame()) {
      bars.erase(event.frame().frame_index());
      last.set_frames_done(last.frames_done() + 1);
      if (!quiet)
        std::fprintf(stderr, "rod: job %s frame %d done in %.2f s\n", job_id.c_str(), event.frame().frame_number(),
                     event.frame().seconds());
    }
  }
  const auto status = reader->Finish();
  if (!status.ok()) return unexpected(farm::from_status(status, "watch " + job_id));
  return last;
}

Expected<v1::JobStatus> FarmClient::status(const std::string& job_id) {
  v1::GetJobRequest request;
  request.set_job_id(job_id);
  auto response = unary<v1::GetJobResponse>("job " + job_id, [&](auto& stub, auto* context, auto* out) {
    return stub.GetJob(context, request, out);
  });
  if (!response) return unexpected(response.error());
  return response->status();
}

Expected<std::vector<v1::JobStatus>> FarmClient::list(std::uint32_t limit) {
  v1::ListJobsRequest request;
  request.set_limit(limit);
  auto response = unary<v1::ListJobsResponse>("jobs", [&](auto& stub, auto* context, auto* out) {
    return stub.ListJobs(context, request, out);
  });
  if (!response) return unexpected(response.error());
  return std::vector<v1::JobStatus>(response->jobs().begin(), response->jobs().end());
}

Expected<v1::JobStatus> FarmClient::cancel(const std::string& job_id) {
  v1::CancelJobRequest request;
  request.set_job_id(job_id);
  auto response = unary<v1::CancelJobResponse>("cancel " + job_id, [&](auto& stub, auto* context, auto* out) {
    return stub.CancelJob(context, request, out);
  });
  if (!response) return unexpected(response.error());
  return response->status();
}

Expected<std::vector<fs::path>> FarmClient::fetch(const std::string& job_id, const fs::path& dir,
                                                  bool cache_records) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) return fail(ErrorCode::io, dir.string() + ": cannot create folder: " + ec.message());
  auto stub = v1::RenderService::NewStub(m_channel);
  grpc::ClientContext context;
  farm::prepare_call(context, m_options, std::chrono::minutes(30));
  v1::FetchResultRequest request;
  request.set_job_id(job_id);
  request.set_cache_records(cache_records);
  auto reader = stub->FetchResult(&context, request);
  v1::FetchResultResponse chunk;
  std::vector<fs::path> written;
  std::unique_ptr<std::FILE, decltype(&std::fclose)> out(nullptr, &std::fclose);
  fs::path part, target;
  while (reader->Read(&chunk)) {
    if (!out) {
      if (chunk.file_name().empty() || chunk.file_name().find('/') != std::string::npos ||
          chunk.file_name().find("..") != std::string::npos)
        return fail(ErrorCode::invalid_input, "fetch: the scheduler sent a bad file name \"" + chunk.file_name() + "\"");
      target = dir / chunk.file_name();
      part = dir / fmt::format(".{}.part{}", chunk.file_name(), ::getpid());
      out.reset(std::fopen(part.c_str(), "wb"));
      if (!out) return fail(ErrorCode::io, part.string() + ": cannot write");
    }
    if (std::fwrite(chunk.data().data(), 1, chunk.data().size(), out.get()) != chunk.data().size())
      return fail(ErrorCode::io, part.string() + ": write failed");
    if (chunk.last()) {
      out.reset();
      fs::rename(part, target, ec);
      if (ec) return fail(ErrorCode::io, target.string() + ": " + ec.message());
      written.push_back(target);
    }
  }
  const auto status = reader->Finish();
  if (out) {
    out.reset();
    fs::remove(part, ec);
  }
  if (!status.ok()) return unexpected(farm::from_status(status, "fetch " + job_id));
  return written;
}

}  // namespace rod::cli
