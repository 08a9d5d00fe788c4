// Output checks before any work and atomic writes (a temporary file beside
// the target, then rename).
#include "usvdmpc/base/files.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <optional>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "usvdmpc/base/errors.h"

namespace usvdmpc {

using nlohmann::json;

namespace {

// The identity of an existing file, or nothing.
std::optional<std::pair<dev_t, ino_t>> FileId(const std::string& path) {
  struct stat st;
  if (::stat(path.c_str(), &st) != 0) return std::nullopt;
  return std::pair{st.st_dev, st.st_ino};
}

// An existing path that is not a regular file (directory, device, fifo,
// socket), described; "" otherwise.
std::string NotRegular(const std::string& path) {
  struct stat st;
  if (::stat(path.c_str(), &st) != 0) return "";
  if (S_ISREG(st.st_mode)) return "";
  if (S_ISDIR(st.st_mode)) return "it is a directory";
  if (S_ISCHR(st.st_mode) || S_ISBLK(st.st_mode)) return "it is a device";
  return "it is not a regular file";
}

}  // namespace

void CheckOutputFiles(const std::vector<std::string>& outputs,
                      const std::vector<std::string>& inputs) {
  namespace fs = std::filesystem;
  std::vector<std::pair<std::string, std::string>> seen;  // output, its normal path
  for (const std::string& out : outputs) {
    if (out.empty() || out == "-") continue;
    const std::string why = NotRegular(out);
    if (!why.empty()) throw InputError(out, "", "cannot write an output here: " + why);
    std::error_code ec;
    const fs::path absolute = fs::absolute(out, ec);
    const fs::path dir = absolute.parent_path();
    if (!fs::is_directory(dir, ec)) {
      throw InputError(out, "", "cannot write an output here: no such directory " + dir.string());
    }
    // access() says yes to root on a read-only file system (/proc): create
    // and remove a probe file, which is what the write will need.
    const fs::path probe = dir / (".usvdmpc-probe-" + std::to_string(::getpid()));
    const int fd = ::open(probe.c_str(), O_WRONLY | O_CREAT | O_EXCL, 0600);
    if (fd < 0) {
      throw InputError(out, "", "cannot write an output here: " + dir.string() + ": " +
                                    std::strerror(errno));
    }
    ::close(fd);
    ::unlink(probe.c_str());
    if (fs::exists(absolute, ec) && ::access(absolute.c_str(), W_OK) != 0) {
      throw InputError(out, "", std::string("cannot write an output here: ") + std::strerror(errno));
    }
    const std::string normal = fs::weakly_canonical(absolute, ec).string();
    const auto id = FileId(out);
    for (const std::string& in : inputs) {
      if (in.empty() || in == "-") continue;
      const auto in_id = FileId(in);
      const bool same = (id && in_id && *id == *in_id) ||
                        fs::weakly_canonical(fs::absolute(in, ec), ec).string() == normal;
      if (same) throw InputError(out, "", "is also an input (" + in + "): it would be overwritten");
    }
    for (const auto& [other, other_normal] : seen) {
      if (other_normal == normal || (id && FileId(other) == id)) {
        throw InputError(out, "", "is also given as another output (" + other + ")");
      }
    }
    seen.emplace_back(out, normal);
  }
}

void WriteFileAtomically(const std::string& file,
                         const std::function<void(std::ostream&)>& write) {
  // Only ever a regular file the tool creates or replaces.
  if (const std::string why = NotRegular(file); !why.empty()) {
    throw std::runtime_error("cannot write " + file + ": " + why);
  }
  const std::string temp = file + ".tmp." + std::to_string(::getpid());
  {
    std::ofstream out(temp, std::ios::binary | std::ios::trunc);
    if (!out.is_open()) {
      throw std::runtime_error("cannot write " + temp + ": " + std::strerror(errno));
    }
    try {
      write(out);
    } catch (const std::exception& e) {
      out.close();
      std::remove(temp.c_str());
      throw std::runtime_error("cannot write " + file + ": " + e.what());
    }
    out.flush();
    out.close();
    if (out.fail()) {
      std::remove(temp.c_str());
      throw std::runtime_error("cannot write " + temp + " (disk full?)");
    }
  }
  if (std::rename(temp.c_str(), file.c_str()) != 0) {
    const std::string reason = std::strerror(errno);
    std::remove(temp.c_str());
    throw std::runtime_error("cannot rename " + temp + " to " + file + ": " + reason);
  }
}

void WriteJsonAtomically(const std::string& file, const json& doc, int indent) {
  std::string text;
  try {
    // Serialize first: invalid UTF-8 in a string throws here, before any file
    // exists.
    text = doc.dump(indent) + "\n";
  } catch (const json::exception& e) {
    throw std::runtime_error("cannot write " + file + ": " + e.what());
  }
  WriteFileAtomically(file, [&](std::ostream& out) {
    out.write(text.data(), static_cast<std::streamsize>(text.size()));
  });
}

}  // namespace usvdmpc
