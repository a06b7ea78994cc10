#include "apps/arapd-report/png_render.h"

#include <unistd.h>

#include <array>
#include <cctype>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string_view>
#include <vector>

#include "geometry/core/file_util.h"

namespace arapd::apps::report {
namespace fs = std::filesystem;

namespace {

std::string shell_quote(const std::string& text) {
  std::string out = "'";
  for (char c : text) {
    if (c == '\'')
      out += "'\\''";
    else
      out += c;
  }
  return out + "'";
}

std::string file_url(const fs::path& path) {
  static const char kHex[] = "0123456789ABCDEF";
  std::string url = "file://";
  for (unsigned char c : fs::absolute(path).lexically_normal().string()) {
    if (std::isalnum(c) || c == '/' || c == '-' || c == '_' || c == '.' || c == '~') {
      url += static_cast<char>(c);
    } else {
      url += '%';
      url += kHex[c >> 4];
      url += kHex[c & 15];
    }
  }
  return url;
}

std::vector<unsigned char> decode_base64(const std::string& text) {
  std::array<int, 256> value;
  value.fill(-1);
  const std::string alphabet = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  for (std::size_t i = 0; i < alphabet.size(); ++i)
    value[static_cast<unsigned char>(alphabet[i])] = int(i);
  std::vector<unsigned char> out;
  out.reserve(text.size() / 4 * 3);
  unsigned bits = 0;
  int count = 0;
  for (unsigned char c : text) {
    if (c == '=') break;
    if (value[c] < 0) throw std::runtime_error("the page's PNG list holds a non-base64 character");
    bits = (bits << 6) | unsigned(value[c]);
    count += 6;
    if (count >= 8) {
      count -= 8;
      out.push_back(static_cast<unsigned char>((bits >> count) & 0xFF));
    }
  }
  return out;
}

bool safe_name(const std::string& name) {
  if (name.empty() || name[0] == '.') return false;
  for (unsigned char c : name)
    if (!std::isalnum(c) && c != '_' && c != '-' && c != '.') return false;
  return name.size() > 4 && name.compare(name.size() - 4, 4, ".png") == 0;
}

bool on_path(const std::string& program) {
  const char* path = std::getenv("PATH");
  std::istringstream dirs(path ? path : "");
  std::string dir;
  while (std::getline(dirs, dir, ':'))
    if (!dir.empty() && ::access((fs::path(dir) / program).c_str(), X_OK) == 0) return true;
  return false;
}

std::string tail_of(const fs::path& file, std::size_t lines) {
  std::ifstream in(file);
  std::vector<std::string> all;
  for (std::string line; std::getline(in, line);) all.push_back(line);
  std::string out;
  for (std::size_t i = all.size() > lines ? all.size() - lines : 0; i < all.size(); ++i)
    out += "\n  " + all[i];
  return out;
}

}  // namespace

std::string find_chromium(const std::string& given) {
  if (!given.empty()) return ::access(given.c_str(), X_OK) == 0 || on_path(given) ? given : "";
  for (const char* program : {"chromium", "chromium-browser", "google-chrome"})
    if (on_path(program)) return program;
  return "";
}

int render_pngs(const fs::path& dir, const PngOptions& options) {
  const std::string browser = find_chromium(options.chromium);
  if (browser.empty())
    throw std::runtime_error(
        "--png needs headless Chromium and none was found (Debian: apt-get install chromium, or "
        "scripts/install-deps.sh; or name the program with --chromium)");
  // A private profile, so a running browser of the user's is neither touched nor reused.
  std::string profile_template = (fs::temp_directory_path() / "arapd-report-XXXXXX").string();
  if (!::mkdtemp(profile_template.data()))
    throw std::runtime_error("cannot make a temporary browser profile folder");
  const fs::path profile = profile_template;
  const fs::path stderr_file = profile / "browser-stderr.txt";
  std::ostringstream command;
  command << "timeout " << options.timeout_s << " " << shell_quote(browser)
          << " --headless --disable-gpu --use-angle=swiftshader --enable-unsafe-swiftshader"
          << " --no-first-run --no-default-browser-check --disable-extensions --mute-audio"
          << " --user-data-dir=" << shell_quote(profile.string())
          << (::geteuid() == 0 ? " --no-sandbox" : "")  // Chromium refuses its sandbox as root
          << " --virtual-time-budget=600000 --window-size=1280,1024 --dump-dom "
          << shell_quote(file_url(dir / "index.html") +
                         "?render=png&size=" + std::to_string(options.size))
          << " 2>" << shell_quote(stderr_file.string());
  std::string dom;
  FILE* pipe = ::popen(command.str().c_str(), "r");
  if (!pipe) {
    fs::remove_all(profile);
    throw std::runtime_error("cannot start " + browser);
  }
  std::array<char, 1 << 16> chunk;
  for (std::size_t n; (n = std::fread(chunk.data(), 1, chunk.size(), pipe)) > 0;)
    dom.append(chunk.data(), n);
  const int status = ::pclose(pipe);
  const std::string messages = tail_of(stderr_file, 8);
  fs::remove_all(profile);

  const std::string begin = "<pre id=\"arapd-png\">", end = "</pre>";
  const std::size_t at = dom.find(begin);
  if (status != 0 || at == std::string::npos) {
    const std::size_t error = dom.find("ARAPD-RENDER-ERROR:");
    throw std::runtime_error(
        browser + " did not render the report (exit status " + std::to_string(status) + ")" +
        (error != std::string::npos ? ": " + dom.substr(error, dom.find('<', error) - error) : "") +
        (messages.empty() ? "" : "; its last messages:" + messages));
  }
  const std::size_t stop = dom.find(end, at);
  std::istringstream list(dom.substr(at + begin.size(), stop - at - begin.size()));
  fs::create_directories(dir / "png");
  int written = 0;
  for (std::string line; std::getline(list, line);) {
    const std::size_t space = line.find(' ');
    if (space == std::string::npos) continue;
    const std::string name = line.substr(0, space);
    std::string data = line.substr(space + 1);
    const std::string prefix = "data:image/png;base64,";
    if (!safe_name(name) || data.rfind(prefix, 0) != 0)
      throw std::runtime_error("the report page listed an unexpected PNG entry '" + name + "'");
    const std::vector<unsigned char> bytes = decode_base64(data.substr(prefix.size()));
    geometry::write_file_atomically(
        (dir / "png" / name).string(),
        std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()));
    ++written;
  }
  if (written == 0) throw std::runtime_error(browser + " rendered the report but listed no PNG");
  return written;
}

}  // namespace arapd::apps::report
