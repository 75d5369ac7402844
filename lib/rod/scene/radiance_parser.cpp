#include "rod/scene/radiance_parser.h"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <fstream>
#include <map>
#include <new>
#include <optional>
#include <set>
#include <unordered_map>

#include <fmt/format.h>

#include "rod/core/log.h"
#include "rod/scene/genbox.h"
#include "rod/scene/object_types.h"
#include "rod/scene/radiance_binary.h"
#include "rod/scene/xform_command.h"

extern char** environ;

namespace rod {
namespace {

namespace fs = std::filesystem;

constexpr std::size_t kMaxWordBytes = 1 << 16;         // Radiance's MAXSTR is 512
constexpr std::size_t kMaxCommandLineBytes = 1 << 16;  // Radiance reads 2047
constexpr std::size_t kMaxErrorBytes = 4096;           // of a command's standard error
constexpr int kMaxGeometryWarnings = 20;

bool is_space(char c) {
  return c == ' ' || c == '\t' || c == '\n' || c == '\v' || c == '\f' || c == '\r';
}
bool is_binary(char c) {
  const auto u = static_cast<unsigned char>(c);
  return (u < 0x20 && !is_space(c)) || u == 0x7f;
}

/// A command as one short line for messages.
std::string abbreviate(std::string_view cmd, std::size_t max_chars = 160) {
  std::string s;
  bool space = false;
  for (std::size_t i = 0; i < cmd.size(); ++i) {
    char c = cmd[i];
    if (c == '\\' && i + 1 < cmd.size() && cmd[i + 1] == '\n') c = ' ', ++i;
    if (is_space(c)) {
      space = !s.empty();
      continue;
    }
    if (space) s += ' ';
    space = false;
    s += is_binary(c) ? '?' : c;
  }
  if (s.size() > max_chars) s = s.substr(0, max_chars - 3) + "...";
  return s;
}

// ---- fgetword(): white-space separated words, quotes anywhere in a word ----

class Scanner {
 public:
  enum class Word { ok, end, unterminated_quote, binary, too_long };

  explicit Scanner(std::string_view text) : m_text(text) {}

  /// Skips white space; false at the end of the text.
  bool skip_space() {
    while (m_pos < m_text.size() && is_space(m_text[m_pos])) advance();
    return m_pos < m_text.size();
  }
  char peek() const { return m_text[m_pos]; }
  int line() const { return m_line; }

  /// A comment: up to the end of the line.
  void skip_comment() {
    while (m_pos < m_text.size() && m_text[m_pos] != '\n') ++m_pos;
  }

  /// fgetline(): the line from '!' on, with backslash-escaped newlines kept.
  std::optional<std::string> command_line() {
    std::string s;
    while (m_pos < m_text.size()) {
      char c = m_text[m_pos++];
      if (c == '\r') {
        if (m_pos < m_text.size() && m_text[m_pos] == '\n') ++m_pos, ++m_line;
        c = '\n';
      } else if (c == '\n') {
        ++m_line;
      }
      if (c == '\n' && (s.empty() || s.back() != '\\')) break;
      s += c;
      if (s.size() > kMaxCommandLineBytes) return std::nullopt;
    }
    return s;
  }

  Word word(std::string& out) {
    out.clear();
    while (m_pos < m_text.size() && is_space(m_text[m_pos])) advance();
    if (m_pos >= m_text.size()) return Word::end;
    char quote = 0;
    while (m_pos < m_text.size()) {
      const char c = m_text[m_pos];
      if (quote != 0 && c == quote) {
        quote = 0;
      } else if (quote == 0 && (c == '"' || c == '\'')) {
        quote = c;
      } else {
        if (quote == 0 && is_space(c)) break;
        if (is_binary(c)) return Word::binary;
        out += c;
        if (out.size() > kMaxWordBytes) return Word::too_long;
      }
      advance();
    }
    return quote != 0 ? Word::unterminated_quote : Word::ok;
  }

 private:
  void advance() {
    if (m_text[m_pos++] == '\n') ++m_line;
  }

  std::string_view m_text;
  std::size_t m_pos = 0;
  int m_line = 1;
};

// ---- the shell's words, for the pipelines we run without a shell ----

struct Stage {
  std::vector<std::string> argv;
  std::size_t pipe_at = 0;  ///< offset of the '|' before this stage (0 for the first)
};

/// Splits a command line made of plain words, quotes and '|' the way /bin/sh does; nullopt
/// when it uses anything else of the shell (redirection, variables, globs, lists, ...).
std::optional<std::vector<Stage>> split_simple_pipeline(std::string_view cmd) {
  std::vector<Stage> stages(1);
  std::string word;
  bool in_word = false;
  auto end_word = [&] {
    if (in_word) stages.back().argv.push_back(std::move(word));
    word.clear();
    in_word = false;
  };
  for (std::size_t i = 0; i < cmd.size(); ++i) {
    const char c = cmd[i];
    if (c == ' ' || c == '\t' || c == '\n') {
      end_word();
    } else if (c == '\\') {
      if (i + 1 >= cmd.size()) return std::nullopt;
      if (cmd[++i] != '\n') word += cmd[i], in_word = true;
    } else if (c == '\'') {
      const auto close = cmd.find('\'', i + 1);
      if (close == std::string_view::npos) return std::nullopt;
      word += cmd.substr(i + 1, close - i - 1);
      in_word = true;
      i = close;
    } else if (c == '"') {
      in_word = true;
      for (++i; i < cmd.size() && cmd[i] != '"'; ++i) {
        if (cmd[i] == '$' || cmd[i] == '`') return std::nullopt;
        if (cmd[i] == '\\' && i + 1 < cmd.size() && std::strchr("$`\"\\\n", cmd[i + 1])) {
          if (cmd[++i] != '\n') word += cmd[i];
          continue;
        }
        word += cmd[i];
      }
      if (i >= cmd.size()) return std::nullopt;
    } else if (c == '|') {
      end_word();
      if (stages.back().argv.empty() || (i + 1 < cmd.size() && cmd[i + 1] == '|'))
        return std::nullopt;
      stages.push_back(Stage{{}, i});
    } else if (std::strchr(";&<>()$`*?[]{}", c) != nullptr ||
               (!in_word && (c == '#' || c == '~')) ||
               (!in_word && stages.back().argv.empty() && c == '!') ||
               (c == '=' && stages.back().argv.empty())) {
      return std::nullopt;
    } else {
      word += c;
      in_word = true;
    }
  }
  end_word();
  if (stages.back().argv.empty()) return std::nullopt;
  return stages;
}

bool names_program(const std::string& word, std::string_view program) {
  return word == program ||
         (word.size() > program.size() && word.ends_with(program) &&
          word[word.size() - program.size() - 1] == '/');
}

std::vector<std::string> stage_args(const Stage& s) {
  return std::vector<std::string>(s.argv.begin() + 1, s.argv.end());
}

bool xform_is_native(const Stage& s) {
  if (!names_program(s.argv[0], "xform")) return false;
  for (std::size_t i = 1; i + 1 < s.argv.size(); ++i)
    if (s.argv[i] == "-f" && s.argv[i + 1] == "-") return false;
  return true;
}

bool genbox_stage_is_native(const Stage& s) {
  return names_program(s.argv[0], "genbox") && genbox_is_native(stage_args(s));
}

// ---- running a command through /bin/sh ----

struct ChildOutput {
  std::string out, err;
  int status = 0;      // exit status, or the signal number when signaled
  bool signaled = false;
  bool timed_out = false;
  bool too_long = false;
};

std::string errno_text(int e) { return std::strerror(e); }

Expected<ChildOutput> run_shell(const std::string& command, const fs::path& dir,
                                std::uint64_t max_output, double timeout_s) {
  int out_pipe[2], err_pipe[2];
  if (::pipe2(out_pipe, O_CLOEXEC) != 0)
    return fail(ErrorCode::io, "cannot make a pipe: " + errno_text(errno));
  if (::pipe2(err_pipe, O_CLOEXEC) != 0) {
    const int e = errno;
    ::close(out_pipe[0]);
    ::close(out_pipe[1]);
    return fail(ErrorCode::io, "cannot make a pipe: " + errno_text(e));
  }
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 0, "/dev/null", O_RDONLY, 0);
  posix_spawn_file_actions_adddup2(&actions, out_pipe[1], 1);
  posix_spawn_file_actions_adddup2(&actions, err_pipe[1], 2);
  posix_spawn_file_actions_addchdir_np(&actions, dir.c_str());
  posix_spawnattr_t attr;
  posix_spawnattr_init(&attr);
  sigset_t defaults, empty;
  sigemptyset(&empty);
  sigemptyset(&defaults);
  sigaddset(&defaults, SIGPIPE);
  sigaddset(&defaults, SIGINT);
  sigaddset(&defaults, SIGTERM);
  posix_spawnattr_setsigdefault(&attr, &defaults);
  posix_spawnattr_setsigmask(&attr, &empty);
  posix_spawnattr_setpgroup(&attr, 0);  // own group: a timeout kills the whole pipeline
  posix_spawnattr_setflags(&attr, POSIX_SPAWN_SETPGROUP | POSIX_SPAWN_SETSIGDEF |
                                      POSIX_SPAWN_SETSIGMASK);
  std::string sh = "sh", dash_c = "-c", cmd = command;
  char* argv[] = {sh.data(), dash_c.data(), cmd.data(), nullptr};
  pid_t pid = 0;
  const int rc = posix_spawn(&pid, "/bin/sh", &actions, &attr, argv, environ);
  posix_spawn_file_actions_destroy(&actions);
  posix_spawnattr_destroy(&attr);
  ::close(out_pipe[1]);
  ::close(err_pipe[1]);
  if (rc != 0) {
    ::close(out_pipe[0]);
    ::close(err_pipe[0]);
    return fail(ErrorCode::io, fmt::format("cannot run /bin/sh in {}: {}", dir.string(),
                                           errno_text(rc)));
  }
  ChildOutput result;
  const auto deadline = std::chrono::steady_clock::now() +
                        std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                            std::chrono::duration<double>(timeout_s));
  pollfd fds[2] = {{out_pipe[0], POLLIN, 0}, {err_pipe[0], POLLIN, 0}};
  int open_fds = 2;
  char buffer[65536];
  while (open_fds > 0) {
    int wait_ms = -1;
    if (timeout_s > 0) {
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
          deadline - std::chrono::steady_clock::now());
      if (left.count() <= 0) {
        result.timed_out = true;
        break;
      }
      wait_ms = int(std::min<long long>(left.count(), 1000));
    }
    const int n = ::poll(fds, 2, wait_ms);
    if (n < 0 && errno != EINTR) break;
    for (auto& f : fds) {
      if (f.fd < 0 || (f.revents & (POLLIN | POLLHUP | POLLERR)) == 0) continue;
      const ssize_t got = ::read(f.fd, buffer, sizeof buffer);
      if (got < 0 && errno == EINTR) continue;
      if (got <= 0) {
        ::close(f.fd);
        f.fd = -1;
        --open_fds;
        continue;
      }
      if (&f == &fds[0]) {
        result.out.append(buffer, std::size_t(got));
      } else if (result.err.size() < kMaxErrorBytes) {
        result.err.append(buffer, std::min(std::size_t(got), kMaxErrorBytes - result.err.size()));
      }
    }
    if (result.out.size() > max_output) {
      result.too_long = true;
      break;
    }
  }
  if (open_fds > 0) ::kill(-pid, SIGKILL);
  for (auto& f : fds)
    if (f.fd >= 0) ::close(f.fd);
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  if (WIFSIGNALED(status)) {
    result.signaled = true;
    result.status = WTERMSIG(status);
  } else {
    result.status = WEXITSTATUS(status);
  }
  return result;
}

std::string first_line(std::string_view text) {
  while (!text.empty() && is_space(text.front())) text.remove_prefix(1);
  const auto end = text.find('\n');
  return abbreviate(text.substr(0, end), 200);
}

// ---- the loader ----

/// Where the text being read comes from.
struct Source {
  std::string display;  ///< file name in messages
  fs::path dir;         ///< where commands run and names resolve (absolute)
  int depth = 0;
  bool command_output = false;   ///< text written by a command
  SourceLocation command_where;  ///< for command output: the '!' line
  std::string via;               ///< SourceLocation::via of the objects read

  SourceLocation where(int line) const {
    if (command_output) return {command_where.file, command_where.line, via};
    return {display, line, via};
  }
};

class Loader {
 public:
  Loader(const LoadOptions& options, fs::path working_dir)
      : m_opt(options), m_working_dir(std::move(working_dir)) {}

  Expected<void> load_file(const fs::path& file, std::vector<RadObject>& out);
  Expected<void> load_command_line(const std::string& command, std::vector<RadObject>& out);
  Expected<void> read_text(std::string_view text, const Source& src, std::vector<RadObject>& out);
  Expected<SceneDescription> resolve(std::vector<RadObject> raw);
  fs::path working_dir() const { return m_working_dir; }
  std::vector<std::string> take_files_read() { return std::move(m_files_read); }

 private:
  Expected<void> read_object(Scanner& sc, const Source& src, std::vector<RadObject>& out);
  Expected<void> run_inline(const std::string& command, const Source& src,
                            const SourceLocation& where, std::vector<RadObject>& out);
  Expected<std::vector<RadObject>> run_xform(const Stage& stage,
                                             std::optional<std::vector<RadObject>> input,
                                             const Source& src, const SourceLocation& where,
                                             const std::string& command);
  Expected<std::vector<RadObject>> read_xform_file(const std::string& name, const Source& src,
                                                   const SourceLocation& where,
                                                   const std::string& command);
  /// The text of `path` (shown as `display`), at most max_file_bytes; `what` names it in errors.
  Expected<std::string> read_file(const fs::path& path, const std::string& display,
                                  std::string_view what = "scene file");
  Expected<void> count_objects(std::uint64_t n, const std::string& context);
  /// Finds the function files of the patterns RoD evaluates (and rayinit.cal) on the
  /// search path: SceneDescription::pattern_files, files_read.
  Expected<void> find_pattern_files(SceneDescription& scene);
  /// Reads the octree or mesh file of every `instance` and `mesh` once:
  /// SceneDescription::prototypes, RadObject::prototype, files_read.
  Expected<void> load_prototypes(SceneDescription& scene);
  /// The file that an instance or mesh names: where the search path found it, its
  /// canonical path (one prototype per file) and its name in messages.
  struct ObjectFile {
    fs::path path;
    std::string key;
    std::string shown;
  };
  /// The file that `o` (instance or mesh) names, found as Radiance's getpath() finds it
  /// from the working directory, checked against confinement.
  Expected<ObjectFile> object_file(const RadObject& o);
  /// The bytes of that file (read_file() checks the size limit and adds it to files_read);
  /// errors name `o`.
  Expected<std::string> read_object_file(const RadObject& o, const ObjectFile& file);
  /// The objects of the frozen octree `file` that `o` names, instances in it flattened;
  /// read once per file (`flat`), `stack` the octrees being flattened (a cycle is an error).
  Expected<const std::vector<RadObject>*> octree_objects(
      const RadObject& o, const ObjectFile& file, std::map<std::string, std::vector<RadObject>>& flat,
      std::vector<std::string>& stack);
  /// Radiance's getpath(): a regular file named `name` in `dir` when the name starts with
  /// '/' or '.', else the first along the search path (entries relative to `dir`).
  std::optional<fs::path> find_on_search_path(const fs::path& dir, const std::string& name) const;
  std::string display_name(const fs::path& path) const;

  const LoadOptions& m_opt;
  fs::path m_working_dir;
  struct Reading {
    std::string canonical, display;
  };
  std::vector<Reading> m_include_stack;  // files being read, outermost first
  std::vector<std::string> m_files_read;
  std::map<std::string, ObjectFile> m_object_files;  ///< object_file() by the name an instance or mesh gives
  std::uint64_t m_made = 0;  // objects made so far, against max_objects
};

std::string display_name_of(const fs::path& path, const fs::path& working_dir) {
  const fs::path p = path.lexically_normal();
  const fs::path rel = p.lexically_relative(working_dir);
  if (!rel.empty() && *rel.begin() != "..") return rel.string();
  return p.string();
}

std::string Loader::display_name(const fs::path& path) const {
  return display_name_of(path, m_working_dir);
}

Expected<void> Loader::count_objects(std::uint64_t n, const std::string& context) {
  m_made += n;
  if (m_made > m_opt.max_objects)
    return fail(ErrorCode::limit_exceeded,
                fmt::format("{}: more than {} objects", context, m_opt.max_objects));
  return {};
}

Expected<std::string> Loader::read_file(const fs::path& path, const std::string& display, std::string_view what) {
  std::error_code ec;
  const auto status = fs::status(path, ec);
  if (!ec && fs::exists(status) && !fs::is_regular_file(status))  // no devices, FIFOs, folders
    return fail(ErrorCode::invalid_input,
                fmt::format("cannot open {} \"{}\": not a regular file", what, display));
  const auto size = fs::file_size(path, ec);
  if (!ec && size > m_opt.max_file_bytes)
    return fail(ErrorCode::limit_exceeded,
                fmt::format("{} \"{}\" has {} bytes, more than the limit of {}", what, display,
                            size, m_opt.max_file_bytes));
  std::ifstream in(path, std::ios::binary);
  if (!in)
    return fail(ec ? ErrorCode::not_found : ErrorCode::io,
                fmt::format("cannot open {} \"{}\": {}", what, display,
                            ec ? ec.message() : errno_text(errno)));
  std::string text;
  char buffer[65536];
  while (in.read(buffer, sizeof buffer) || in.gcount() > 0) {
    text.append(buffer, std::size_t(in.gcount()));
    if (text.size() > m_opt.max_file_bytes)
      return fail(ErrorCode::limit_exceeded,
                  fmt::format("{} \"{}\" is longer than the limit of {} bytes", what, display,
                              m_opt.max_file_bytes));
  }
  if (in.bad())
    return fail(ErrorCode::io, fmt::format("cannot read {} \"{}\"", what, display));
  m_files_read.push_back(path.lexically_normal().string());
  return text;
}

Expected<void> Loader::load_file(const fs::path& file, std::vector<RadObject>& out) {
  const fs::path path = (m_working_dir / file).lexically_normal();
  std::error_code ec;
  const std::string canonical = fs::weakly_canonical(path, ec).string();
  auto text = read_file(path, file.string());
  if (!text) return tl::unexpected(text.error());
  Source src{file.string(), path.parent_path(), 0, false, {}, {}};
  m_include_stack.push_back({canonical, file.string()});
  auto r = read_text(*text, src, out);
  m_include_stack.pop_back();
  return r;
}

Expected<void> Loader::load_command_line(const std::string& command,
                                         std::vector<RadObject>& out) {
  Source src{"command line", m_working_dir, 0, false, {}, {}};
  return run_inline(command, src, SourceLocation{"command line", 0, {}}, out);
}

Expected<void> Loader::read_text(std::string_view text, const Source& src,
                                 std::vector<RadObject>& out) {
  Scanner sc(text);
  while (sc.skip_space()) {
    const char c = sc.peek();
    if (c == '#') {
      sc.skip_comment();
    } else if (c == '!') {
      const SourceLocation where = src.command_output ? src.command_where
                                                      : SourceLocation{src.display, sc.line(), {}};
      const auto line = sc.command_line();
      if (!line)
        return fail(ErrorCode::limit_exceeded,
                    fmt::format("{}: inline command longer than {} bytes", to_string(where),
                                kMaxCommandLineBytes));
      if (auto r = run_inline(line->substr(1), src, where, out); !r) return r;
    } else if (auto r = read_object(sc, src, out); !r) {
      return r;
    }
  }
  return {};
}

Expected<void> Loader::read_object(Scanner& sc, const Source& src, std::vector<RadObject>& out) {
  RadObject o;
  const int start_line = sc.line();
  o.where = src.where(start_line);
  // Messages about objects in a command's output also give the line of the output.
  auto bad = [&](std::string_view what, ErrorCode code = ErrorCode::invalid_input) {
    RadObject shown = o;
    if (src.command_output) shown.where.via += fmt::format(", line {}", start_line);
    return object_error(shown, what, code);
  };
  auto bad_word = [&](Scanner::Word w, std::string_view where_in) -> tl::unexpected<Error> {
    switch (w) {
      case Scanner::Word::end: return bad(fmt::format("end of file {}", where_in));
      case Scanner::Word::unterminated_quote: return bad(fmt::format("unterminated quote {}", where_in));
      case Scanner::Word::binary:
        return bad(fmt::format("binary data {}, expected Radiance scene text", where_in));
      case Scanner::Word::too_long:
        return bad(fmt::format("word longer than {} bytes {}", kMaxWordBytes, where_in),
                   ErrorCode::limit_exceeded);
      case Scanner::Word::ok: break;
    }
    return bad("bad word");
  };
  auto prefix = [&]() {
    std::string s = to_string(o.where);
    if (src.command_output) s += fmt::format(" ({}, line {})", src.via, start_line);
    return s;
  };
  auto w = sc.word(o.modifier_name);
  if (w != Scanner::Word::ok) {
    o.type = "object";
    return bad_word(w, "in the modifier");
  }
  std::string type;
  w = sc.word(type);
  if (w == Scanner::Word::end)
    return fail(ErrorCode::invalid_input,
                fmt::format("{}: end of file after modifier \"{}\", expected an object type",
                            prefix(), abbreviate(o.modifier_name, 60)));
  if (w != Scanner::Word::ok || find_object_type(type) == nullptr)
    return fail(ErrorCode::invalid_input,
                fmt::format("{}: \"{}\" (after modifier \"{}\") is not a Radiance object type, "
                            "expected polygon, sphere, cone, ..., plastic, metal, ...",
                            prefix(), abbreviate(type, 60), abbreviate(o.modifier_name, 60)));
  const ObjectType& info = *find_object_type(type);
  o.type = type;
  w = sc.word(o.name);
  if (w != Scanner::Word::ok) {
    o.name.clear();
    return bad_word(w, "before the identifier");
  }
  if (o.modifier_name.find('\t') != std::string::npos)
    return bad(fmt::format("tab in modifier \"{}\"", o.modifier_name));
  if (o.name.find('\t') != std::string::npos) return bad("tab in the identifier");
  if (is_modifier(info.cls) && (o.name == "void" || o.name == "inherit"))
    return bad("illegal modifier name, expected a name other than void and inherit");
  if (info.cls == ObjectClass::alias) {
    std::string old_name;
    w = sc.word(old_name);
    if (w != Scanner::Word::ok) return bad_word(w, "before the name of the aliased modifier");
    o.strings.push_back(std::move(old_name));
  } else {
    std::uint64_t counts[3] = {0, 0, 0};
    static constexpr const char* kList[3] = {"string", "integer", "real"};
    std::string word;
    for (int list = 0; list < 3; ++list) {
      w = sc.word(word);
      if (w != Scanner::Word::ok)
        return bad_word(w, fmt::format("before the {} argument count", kList[list]));
      if (!is_integer_word(word))
        return bad(fmt::format("{} argument count \"{}\", expected an integer", kList[list],
                               abbreviate(word, 40)));
      const std::int64_t n = leading_integer(word);
      if (n < 0)
        return bad(fmt::format("{} {} arguments, expected 0 or more", n, kList[list]));
      if (std::uint64_t(n) > m_opt.max_arguments)
        return bad(fmt::format("{} {} arguments, more than the limit of {}", abbreviate(word, 40),
                               kList[list], m_opt.max_arguments),
                   ErrorCode::limit_exceeded);
      counts[list] = std::uint64_t(n);
      for (std::uint64_t i = 0; i < counts[list]; ++i) {
        w = sc.word(word);
        if (w != Scanner::Word::ok)
          return bad_word(w, fmt::format("in the {} arguments ({} of {} read)", kList[list], i,
                                         counts[list]));
        if (list == 0) {
          o.strings.push_back(word);
        } else if (list == 1) {
          if (!is_integer_word(word))
            return bad(fmt::format("integer argument {} is \"{}\", expected an integer", i + 1,
                                   abbreviate(word, 40)));
          o.integers.push_back(word);
        } else {
          if (!is_real_word(word))
            return bad(fmt::format("real argument {} is \"{}\", expected a number", i + 1,
                                   abbreviate(word, 40)));
          const double v = real_word_value(word);
          if (!std::isfinite(v))
            return bad(fmt::format("real argument {} is \"{}\", expected a finite number", i + 1,
                                   abbreviate(word, 40)));
          o.reals.push_back(v);
        }
      }
    }
  }
  if (o.modifier_name == "inherit" && info.cls != ObjectClass::alias)
    return bad("modifier \"inherit\", which only an alias may have");
  if (src.command_output) o.where.via += fmt::format(", line {}", start_line);
  if (auto r = check_arguments(o); !r) return r;
  o.where.via = src.via;
  if (auto r = count_objects(1, prefix()); !r) return r;
  out.push_back(std::move(o));
  return {};
}

Expected<void> Loader::run_inline(const std::string& command, const Source& src,
                                  const SourceLocation& where, std::vector<RadObject>& out) {
  const std::string shown = abbreviate(command);
  const std::string context = fmt::format("{}: inline command \"{}\"", to_string(where), shown);
  auto with_context = [&](const Error& e) {
    return fail(e.code, context + ": " + e.message);
  };
  if (abbreviate(command).empty()) return {};
  if (src.depth + 1 > m_opt.max_include_depth)
    return fail(ErrorCode::limit_exceeded,
                fmt::format("{}: commands and xform files nested more than {} deep", context,
                            m_opt.max_include_depth));
  const std::string via = fmt::format("in the output of \"!{}\"", shown);
  auto shell = [&](const std::string& text) -> Expected<std::vector<RadObject>> {
    if (!m_opt.allow_commands)
      return fail(ErrorCode::unsupported,
                  fmt::format("{}: inline command \"{}\" not run: pass --allow-commands to run "
                              "it through /bin/sh",
                              to_string(where), shown));
    auto run = run_shell(text, src.dir, m_opt.max_file_bytes, m_opt.command_timeout_s);
    if (!run) return with_context(run.error());
    if (run->timed_out)
      return fail(ErrorCode::io, fmt::format("{}: did not finish within {} s; killed", context,
                                             m_opt.command_timeout_s));
    if (run->too_long)
      return fail(ErrorCode::limit_exceeded,
                  fmt::format("{}: wrote more than {} bytes; killed", context, m_opt.max_file_bytes));
    const std::string err = first_line(run->err);
    if (run->signaled)
      return fail(ErrorCode::io, fmt::format("{}: killed by signal {}{}{}", context, run->status,
                                             err.empty() ? "" : ": ", err));
    if (run->status != 0)
      return fail(ErrorCode::invalid_input,
                  fmt::format("{}: exited with status {}{}{}", context, run->status,
                              err.empty() ? "" : ": ", err));
    if (!err.empty()) logger()->warn("{}: {}", context, err);
    Source child{src.display, src.dir, src.depth + 1, true, where, via};
    std::vector<RadObject> objects;
    if (auto r = read_text(run->out, child, objects); !r) return tl::unexpected(r.error());
    return objects;
  };

  const auto stages = split_simple_pipeline(command);
  Expected<std::vector<RadObject>> result;
  if (!stages) {
    result = shell(command);
  } else {
    // The longest tail of xform (and a leading genbox) stages runs here; what is before it
    // runs through the shell and its output is the tail's standard input.
    std::size_t first = stages->size();
    while (first > 0 && xform_is_native((*stages)[first - 1])) --first;
    if (first > 0 && genbox_stage_is_native((*stages)[first - 1])) --first;
    std::optional<std::vector<RadObject>> objects;
    if (first > 0) {
      const std::size_t end = first < stages->size() ? (*stages)[first].pipe_at : command.size();
      auto prefix = shell(command.substr(0, end));
      if (!prefix) return tl::unexpected(prefix.error());
      objects = std::move(*prefix);
    }
    for (std::size_t s = first; s < stages->size(); ++s) {
      const Stage& stage = (*stages)[s];
      if (names_program(stage.argv[0], "genbox")) {
        auto box = run_genbox(stage_args(stage));
        if (!box) return with_context(box.error());
        for (auto& o : *box) o.where = SourceLocation{where.file, where.line, via};
        if (auto r = count_objects(box->size(), context); !r) return r;
        objects = std::move(*box);
      } else {
        auto next = run_xform(stage, std::move(objects), src, where, command);
        if (!next) return tl::unexpected(next.error());
        objects = std::move(*next);
      }
    }
    result = objects ? std::move(*objects) : std::vector<RadObject>{};
  }
  if (!result) return tl::unexpected(result.error());
  out.insert(out.end(), std::make_move_iterator(result->begin()),
             std::make_move_iterator(result->end()));
  return {};
}

Expected<std::vector<RadObject>> Loader::run_xform(const Stage& stage,
                                                   std::optional<std::vector<RadObject>> input,
                                                   const Source& src, const SourceLocation& where,
                                                   const std::string& command) {
  const std::string context =
      fmt::format("{}: inline command \"{}\"", to_string(where), abbreviate(command));
  ArgumentFileReader read_arguments = [&](const std::string& name) -> Expected<std::string> {
    const fs::path path = (src.dir / name).lexically_normal();
    return read_file(path, display_name(path));
  };
  XformLimits limits{m_opt.max_xform_copies, m_opt.max_include_depth};
  auto runs = plan_xform(stage_args(stage), limits, read_arguments);
  if (!runs) return fail(runs.error().code, context + ": xform: " + runs.error().message);
  std::map<std::string, std::vector<RadObject>> files;  // each file is read once
  std::vector<RadObject> out;
  for (const XformRun& run : *runs) {
    std::vector<RadObject> objects;
    if (run.files.empty()) {
      if (input) objects = *input;
    } else {
      for (const std::string& name : run.files) {
        auto it = files.find(name);
        if (it == files.end()) {
          auto read = read_xform_file(name, src, where, command);
          if (!read) return tl::unexpected(read.error());
          it = files.emplace(name, std::move(*read)).first;
        }
        objects.insert(objects.end(), it->second.begin(), it->second.end());
      }
    }
    if (auto r = count_objects(objects.size(), context); !r) return tl::unexpected(r.error());
    if (auto r = apply_xform(run, objects); !r) return tl::unexpected(r.error());
    out.insert(out.end(), std::make_move_iterator(objects.begin()),
               std::make_move_iterator(objects.end()));
  }
  return out;
}

Expected<std::vector<RadObject>> Loader::read_xform_file(const std::string& name,
                                                         const Source& src,
                                                         const SourceLocation& where,
                                                         const std::string& command) {
  const std::string context =
      fmt::format("{}: inline command \"{}\"", to_string(where), abbreviate(command));
  if (name.empty()) return fail(ErrorCode::invalid_input, context + ": xform: empty file name");
  const std::optional<fs::path> found = find_on_search_path(src.dir, name);
  if (!found)
    return fail(ErrorCode::not_found, fmt::format("{}: xform cannot find file \"{}\"", context, name));
  const fs::path& path = *found;
  std::error_code ec;
  const std::string canonical = fs::weakly_canonical(path, ec).string();
  const std::string shown = display_name(path);
  if (std::any_of(m_include_stack.begin(), m_include_stack.end(),
                  [&](const Reading& r) { return r.canonical == canonical; })) {
    std::string chain;
    for (const auto& f : m_include_stack) chain += f.display + " -> ";
    return fail(ErrorCode::invalid_input,
                fmt::format("{}: include cycle: {}{}", context, chain, shown));
  }
  if (src.depth + 1 > m_opt.max_include_depth)
    return fail(ErrorCode::limit_exceeded,
                fmt::format("{}: xform files nested more than {} deep", context,
                            m_opt.max_include_depth));
  auto text = read_file(path, shown);
  if (!text) return fail(text.error().code, context + ": " + text.error().message);
  Source child{shown, path.parent_path(), src.depth + 1, false, {},
               fmt::format("read by \"!{}\" at {}", abbreviate(command), to_string(where))};
  std::vector<RadObject> objects;
  m_include_stack.push_back({canonical, shown});
  auto r = read_text(*text, child, objects);
  m_include_stack.pop_back();
  if (!r) return tl::unexpected(r.error());
  return objects;
}

Expected<SceneDescription> Loader::resolve(std::vector<RadObject> raw) {
  SceneDescription scene;
  scene.objects.reserve(raw.size());
  std::unordered_map<std::string, std::int32_t> modifiers;
  std::set<std::string> warned_types;
  int geometry_warnings = 0;
  std::string warning;
  for (RadObject& o : raw) {
    if (o.modifier_name == "void") {
      o.modifier = -1;
    } else if (o.modifier_name != "inherit") {
      const auto it = modifiers.find(o.modifier_name);
      if (it == modifiers.end())
        return object_error(o, fmt::format("unknown modifier \"{}\"", o.modifier_name));
      o.modifier = it->second;
    }
    if (o.type == "alias") {
      const std::string old_name = o.strings.at(0);
      const auto it = modifiers.find(old_name);
      if (it == modifiers.end())
        return object_error(o, fmt::format("alias of unknown modifier \"{}\"", old_name));
      const RadObject& target = scene.objects[std::size_t(it->second)];
      o.type = target.type;
      o.strings = target.strings;
      o.integers = target.integers;
      o.reals = target.reals;
      o.alias_of = it->second;
      if (o.modifier_name == "inherit") {
        o.modifier_name = target.modifier_name;
        o.modifier = target.modifier;
      }
    }
    const ObjectType* info = find_object_type(o.type);
    if (info == nullptr) return object_error(o, "unknown type", ErrorCode::internal);
    if (info->cls == ObjectClass::surface && check_geometry(o, warning) == GeometryVerdict::drop) {
      if (geometry_warnings++ < kMaxGeometryWarnings) logger()->warn("{}: {}", describe(o), warning);
      continue;
    }
    if (!warning.empty() && geometry_warnings++ < kMaxGeometryWarnings)
      logger()->warn("{}: {}", describe(o), warning);
    warning.clear();
    // (Mixtures are warned of where the scene is built, which says what stands for them.)
    if ((info->cls == ObjectClass::pattern || info->cls == ObjectClass::texture) &&
        !is_evaluated_pattern(o.type) && warned_types.insert(o.type).second)
      logger()->warn("{}: {}s are not implemented; ignored, the material it modifies is used",
                     describe(o), to_string(info->cls));
    if (is_modifier(info->cls)) modifiers[o.name] = std::int32_t(scene.objects.size());
    scene.objects.push_back(std::move(o));
  }
  if (geometry_warnings > kMaxGeometryWarnings)
    logger()->warn("{} more warnings about degenerate surfaces", geometry_warnings - kMaxGeometryWarnings);
  if (auto ok = load_prototypes(scene); !ok) return unexpected(ok.error());
  if (auto ok = find_pattern_files(scene); !ok) return unexpected(ok.error());
  scene.files_read = take_files_read();
  return scene;
}

std::optional<fs::path> Loader::find_on_search_path(const fs::path& dir, const std::string& name) const {
  // getpath(): names starting with '/' or '.' as they are, others along the search path.
  std::error_code ec;
  const fs::path named(name);
  if (named.is_absolute() || (!name.empty() && name[0] == '.')) {
    if (fs::is_regular_file(dir / named, ec)) return (dir / named).lexically_normal();
    return std::nullopt;
  }
  const std::vector<fs::path> dot{"."};
  for (const fs::path& entry : m_opt.xform_search_path.empty() ? dot : m_opt.xform_search_path)
    if (fs::is_regular_file(dir / entry / named, ec)) return (dir / entry / named).lexically_normal();
  return std::nullopt;
}

Expected<void> Loader::find_pattern_files(SceneDescription& scene) {
  const auto add = [&](const RadObject& o, const std::string& name) -> Expected<void> {
    if (name.empty() || name == "." || scene.pattern_files.count(name)) return {};
    // From the working directory, where Radiance's programs run.
    auto path = find_on_search_path(m_working_dir, name);
    if (!path) return {};  // an error where a pattern that is used needs it (Scene::build)
    if (m_opt.confine_to_working_dir) {
      const fs::path rel = path->lexically_relative(m_working_dir.lexically_normal());
      if (rel.empty() || rel.is_absolute() || *rel.begin() == "..")
        return object_error(o, fmt::format("file \"{}\" lies outside the job's files", name),
                            ErrorCode::invalid_input);
    }
    std::error_code ec;
    const auto bytes = fs::file_size(*path, ec);
    if (!ec && bytes > m_opt.max_file_bytes)
      return object_error(o, fmt::format("file \"{}\" has {} bytes, over the limit of {}", name, bytes,
                                         m_opt.max_file_bytes),
                          ErrorCode::limit_exceeded);
    scene.pattern_files.emplace(name, path->string());
    m_files_read.push_back(path->string());
    return {};
  };
  const RadObject* first = nullptr;
  auto ok = for_each_evaluated_pattern(scene, [&](const RadObject& o) -> Expected<void> {
    if (!first) first = &o;
    for (const std::string& name : pattern_file_names(o))
      if (auto added = add(o, name); !added) return added;
    return {};
  });
  if (!ok) return ok;
  if (first) return add(*first, "rayinit.cal");
  return {};
}

Expected<Loader::ObjectFile> Loader::object_file(const RadObject& o) {
  const std::string& name = o.strings[0];
  // Found once per name: the search starts from the working directory whatever names it
  // (the cabin's trees name one nested octree 2,401 times).
  if (auto known = m_object_files.find(name); known != m_object_files.end()) return known->second;
  const char* what = o.type == "mesh" ? "mesh" : "octree";
  auto path = find_on_search_path(m_working_dir, name);
  if (!path)
    return object_error(o, fmt::format("cannot find {} file \"{}\" (looked on the search path from {})", what,
                                       name, m_working_dir.string()),
                        ErrorCode::not_found);
  if (m_opt.confine_to_working_dir) {
    const fs::path rel = path->lexically_relative(m_working_dir.lexically_normal());
    if (rel.empty() || rel.is_absolute() || *rel.begin() == "..")
      return object_error(o, fmt::format("file \"{}\" lies outside the job's files", name),
                          ErrorCode::invalid_input);
  }
  std::error_code ec;
  return m_object_files.emplace(name, ObjectFile{*path, fs::weakly_canonical(*path, ec).string(), display_name(*path)})
      .first->second;
}

Expected<std::string> Loader::read_object_file(const RadObject& o, const ObjectFile& file) {
  auto bytes = read_file(file.path, file.shown, o.type == "mesh" ? "mesh file" : "octree");
  if (!bytes) return object_error(o, bytes.error().message, bytes.error().code);
  return bytes;
}

namespace {

/// The objects of one octree or mesh file, checked as the text loader checks what it reads:
/// argument counts, transforms, degenerate surfaces dropped (with a warning) and the
/// modifier indexes of what follows them renumbered.
Expected<std::vector<RadObject>> checked_objects(std::vector<RadObject> objects) {
  std::vector<RadObject> kept;
  kept.reserve(objects.size());
  std::vector<std::int32_t> index(objects.size(), -1);
  std::string warning;
  int warnings = 0;
  for (std::size_t i = 0; i < objects.size(); ++i) {
    RadObject& o = objects[i];
    if (auto ok = check_arguments(o); !ok) return unexpected(ok.error());
    const ObjectType* info = find_object_type(o.type);
    if (info->cls == ObjectClass::surface && check_geometry(o, warning) == GeometryVerdict::drop) {
      if (warnings++ < 3) logger()->warn("{}: {}", describe(o), warning);
      continue;
    }
    if (o.modifier >= 0) o.modifier = index[std::size_t(o.modifier)];
    if (o.alias_of >= 0) o.alias_of = index[std::size_t(o.alias_of)];
    index[i] = std::int32_t(kept.size());
    kept.push_back(std::move(o));
  }
  return kept;
}

}  // namespace

Expected<const std::vector<RadObject>*> Loader::octree_objects(
    const RadObject& o, const ObjectFile& file, std::map<std::string, std::vector<RadObject>>& flat,
    std::vector<std::string>& stack) {
  const std::string& key = file.key;
  if (auto it = flat.find(key); it != flat.end()) return &it->second;
  if (std::find(stack.begin(), stack.end(), key) != stack.end())
    return object_error(o, fmt::format("octree \"{}\" instances itself", o.strings[0]));
  if (stack.size() >= std::size_t(m_opt.max_include_depth))
    return object_error(o, fmt::format("instances nested more than {} deep", m_opt.max_include_depth),
                        ErrorCode::limit_exceeded);
  auto bytes = read_object_file(o, file);
  if (!bytes) return unexpected(bytes.error());
  auto read = read_octree_objects(*bytes, file.shown);
  if (!read) return object_error(o, read.error().message, read.error().code);
  auto objects = checked_objects(std::move(*read));
  if (!objects) return unexpected(objects.error());
  // Embree, as Debian builds it, has one level of instancing (RTC_MAX_INSTANCE_LEVEL_COUNT
  // 1): instances inside an instanced octree become copies of their objects, transformed as
  // xform transforms them (patterns get the transform words, so they keep their frame).
  // First every nested octree (flattened once, into `flat`) and every instance's
  // transform, in the file's order (so the first error is the same), which sizes `out`
  // once: grown as it filled, the flattened objects were moved up to twice over (the
  // cabin's trees: 372,808 of them).
  struct Nested {
    const std::vector<RadObject>* objects = nullptr;
    XformRun run;
  };
  std::vector<Nested> nested(objects->size());
  std::size_t total = 0;
  stack.push_back(key);
  for (std::size_t i = 0; i < objects->size(); ++i) {
    const RadObject& inner = (*objects)[i];
    if (inner.type == "mesh")
      return object_error(inner, "a mesh inside an instanced octree is not supported; place it in the scene",
                          ErrorCode::unsupported);
    if (inner.type != "instance") {
      ++total;
      continue;
    }
    auto inner_file = object_file(inner);
    if (!inner_file) return unexpected(inner_file.error());
    auto placed = octree_objects(inner, *inner_file, flat, stack);
    if (!placed) return unexpected(placed.error());
    Nested& n = nested[i];
    n.objects = *placed;
    n.run.transform_words.assign(inner.strings.begin() + 1, inner.strings.end());
    if (auto used = parse_xf(n.run.transform_words, n.run.transform); !used)
      return object_error(inner, used.error().message, used.error().code);
    if (auto ok = count_objects(n.objects->size(), describe(inner)); !ok) return unexpected(ok.error());
    total += n.objects->size();
  }
  std::vector<RadObject> out;
  out.reserve(total);
  // Where each object of this file went in `out`: the copies an instance adds shift the
  // objects after it.
  std::vector<std::int32_t> at(objects->size(), -1);
  for (std::size_t i = 0; i < objects->size(); ++i) {
    RadObject& inner = (*objects)[i];
    if (inner.modifier >= 0) inner.modifier = at[std::size_t(inner.modifier)];
    if (inner.alias_of >= 0) inner.alias_of = at[std::size_t(inner.alias_of)];
    if (inner.type != "instance") {
      at[i] = std::int32_t(out.size());
      out.push_back(std::move(inner));
      continue;
    }
    const std::vector<RadObject>& placed = *nested[i].objects;
    const std::size_t start = out.size();
    out.insert(out.end(), placed.begin(), placed.end());
    const std::span<RadObject> copy(out.data() + start, placed.size());
    if (auto ok = apply_xform(nested[i].run, copy, false); !ok) return unexpected(ok.error());
    const auto offset = std::int32_t(start);
    const std::string via = fmt::format("placed by {}", describe(inner));
    for (RadObject& c : copy) {
      if (c.modifier >= 0) c.modifier += offset;
      if (c.alias_of >= 0) c.alias_of += offset;
      // o_instance(): a modifier other than void replaces the materials of every surface.
      if (inner.modifier >= 0 && find_object_type(c.type)->cls == ObjectClass::surface) {
        c.modifier = inner.modifier;
        c.modifier_name = inner.modifier_name;
      }
      c.where.via = via;
    }
  }
  stack.pop_back();
  return &flat.emplace(key, std::move(out)).first->second;
}

Expected<void> Loader::load_prototypes(SceneDescription& scene) {
  std::map<std::string, std::vector<RadObject>> flat;
  std::map<std::string, std::int32_t> known;  // canonical path -> prototype
  std::vector<std::pair<std::size_t, std::string>> octrees;  // prototype, its key in `flat`
  for (RadObject& o : scene.objects) {
    if (o.type != "instance" && o.type != "mesh") continue;
    auto file = object_file(o);
    if (!file) return unexpected(file.error());
    const std::string key = file->key + (o.type == "mesh" ? "#mesh" : "");
    if (auto it = known.find(key); it != known.end()) {
      o.prototype = it->second;
      continue;
    }
    Prototype p;
    p.file = o.strings[0];
    p.path = file->path.string();
    p.is_mesh = o.type == "mesh";
    if (p.is_mesh) {
      auto bytes = read_object_file(o, *file);
      if (!bytes) return unexpected(bytes.error());
      auto mesh = read_mesh_file(*bytes, file->shown);
      if (!mesh) return object_error(o, mesh.error().message, mesh.error().code);
      for (const RadObject& m : mesh->objects)
        if (find_object_type(m.type)->cls == ObjectClass::surface)
          return object_error(m, "a surface among a mesh's materials");
      auto objects = checked_objects(std::move(mesh->objects));
      if (!objects) return unexpected(objects.error());
      p.objects = std::move(*objects);
      p.mesh = std::move(mesh->geometry);
      if (auto ok = count_objects(p.mesh.triangles.size(), describe(o)); !ok) return unexpected(ok.error());
    } else {
      std::vector<std::string> stack;
      auto objects = octree_objects(o, *file, flat, stack);
      if (!objects) return unexpected(objects.error());
      octrees.emplace_back(scene.prototypes.size(), file->key);  // moved out at the end
    }
    o.prototype = std::int32_t(scene.prototypes.size());
    known.emplace(key, o.prototype);
    scene.prototypes.push_back(std::move(p));
  }
  // A later octree may nest one placed before: the flattened objects leave `flat` (held
  // once, not copied) only when no octree is left to read.
  for (const auto& [index, key] : octrees) scene.prototypes[index].objects = std::move(flat.at(key));
  return {};
}

Expected<fs::path> absolute_working_dir(const LoadOptions& options) {
  std::error_code ec;
  fs::path dir = options.working_dir.empty() ? fs::current_path(ec) : options.working_dir;
  if (ec) return fail(ErrorCode::io, "cannot get the current directory: " + ec.message());
  dir = fs::absolute(dir, ec);
  if (ec) return fail(ErrorCode::io, "cannot make the working directory absolute: " + ec.message());
  return dir.lexically_normal();
}

template <typename F>
Expected<SceneDescription> guarded(F&& f) {
  try {
    return f();
  } catch (const std::bad_alloc&) {
    return fail(ErrorCode::limit_exceeded, "out of memory while loading the scene");
  } catch (const std::exception& e) {
    return fail(ErrorCode::internal, std::string("while loading the scene: ") + e.what());
  }
}

}  // namespace

Expected<SceneDescription> load_radiance(std::span<const std::filesystem::path> files,
                                         const LoadOptions& options) {
  return guarded([&]() -> Expected<SceneDescription> {
    auto dir = absolute_working_dir(options);
    if (!dir) return tl::unexpected(dir.error());
    Loader loader(options, *dir);
    std::vector<RadObject> raw;
    for (const fs::path& file : files) {
      const std::string name = file.string();
      auto r = !name.empty() && name[0] == '!' ? loader.load_command_line(name.substr(1), raw)
                                               : loader.load_file(file, raw);
      if (!r) return tl::unexpected(r.error());
    }
    return loader.resolve(std::move(raw));
  });
}

Expected<SceneDescription> parse_radiance_text(std::string_view text, std::string_view file_name,
                                               const LoadOptions& options) {
  return guarded([&]() -> Expected<SceneDescription> {
    auto dir = absolute_working_dir(options);
    if (!dir) return tl::unexpected(dir.error());
    Loader loader(options, *dir);
    std::vector<RadObject> raw;
    Source src{std::string(file_name), *dir, 0, false, {}, {}};
    if (auto r = loader.read_text(text, src, raw); !r) return tl::unexpected(r.error());
    return loader.resolve(std::move(raw));
  });
}

}  // namespace rod
