// Strict JSON reading: malformed text, nesting deeper than kMaxJsonDepth, a
// number out of double's range and a duplicated key are InputErrors with the
// line and byte or the JSON path; files are read with errors naming them.
#include "usvdmpc/base/json.h"

#include <sys/stat.h>

#include <algorithm>
#include <cerrno>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <functional>
#include <iterator>
#include <set>
#include <string>
#include <vector>

#include "base/json_detail.h"

namespace usvdmpc {

using nlohmann::json;
using internal::Child;
using internal::Element;
using internal::ErrorLocator;
using internal::TooDeepAt;
using internal::TooDeepMessage;

namespace {

// Tracks object keys while parsing, so that a duplicated key (which the
// parser would silently resolve to its last value) is reported with its path.
class DuplicateKeyFinder {
 public:
  template <typename BasicJson>
  bool operator()(int /*depth*/, json::parse_event_t event, BasicJson& parsed) {
    switch (event) {
      case json::parse_event_t::object_start:
        EnterValue();
        frames_.push_back(Frame{true, {}, {}, 0});
        break;
      case json::parse_event_t::array_start:
        EnterValue();
        frames_.push_back(Frame{false, {}, {}, 0});
        break;
      case json::parse_event_t::object_end:
      case json::parse_event_t::array_end:
        if (!frames_.empty()) frames_.pop_back();
        break;
      case json::parse_event_t::key: {
        Frame& frame = frames_.back();
        frame.key = parsed.template get<std::string>();
        if (!frame.keys.insert(frame.key).second && duplicate_.empty()) {
          duplicate_ = CurrentPath();
        }
        break;
      }
      case json::parse_event_t::value:
        EnterValue();
        break;
    }
    return true;
  }

  // Path of the first duplicated key, or "".
  const std::string& duplicate() const { return duplicate_; }

 private:
  struct Frame {
    bool is_object;
    std::string key;
    std::set<std::string> keys;
    std::size_t count;  // elements seen so far in a list
  };

  void EnterValue() {
    if (!frames_.empty() && !frames_.back().is_object) ++frames_.back().count;
  }

  std::string CurrentPath() const {
    std::string path;
    for (const Frame& frame : frames_) {
      path = frame.is_object ? Child(path, frame.key) : Element(path, frame.count - 1);
    }
    return path;
  }

  std::vector<Frame> frames_;
  std::string duplicate_;
};

// Line (1-based) of byte `offset` (0-based) of `text`.
std::size_t LineOf(const std::string& text, std::size_t offset) {
  const auto end = text.begin() + static_cast<std::ptrdiff_t>(std::min(offset, text.size()));
  return 1 + static_cast<std::size_t>(std::count(text.begin(), end, '\n'));
}

std::string Where(const std::string& text, std::size_t offset) {
  return "line " + std::to_string(LineOf(text, offset)) + ", byte " + std::to_string(offset + 1);
}

}  // namespace

namespace internal {

std::size_t TooDeepAt(const std::string& text) {
  int depth = 0;
  bool in_string = false, escaped = false;
  for (std::size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (in_string) {
      if (escaped) {
        escaped = false;
      } else if (c == '\\') {
        escaped = true;
      } else if (c == '"') {
        in_string = false;
      }
    } else if (c == '"') {
      in_string = true;
    } else if (c == '[' || c == '{') {
      if (++depth > kMaxJsonDepth) return i;
    } else if ((c == ']' || c == '}') && depth > 0) {
      --depth;
    }
  }
  return std::string::npos;
}

std::string TooDeepMessage(const std::string& text, std::size_t at) {
  return "lists and objects nested deeper than " + std::to_string(kMaxJsonDepth) + " levels (" +
         Where(text, at) + ")";
}

}  // namespace internal

namespace {

template <typename BasicJson>
BasicJson ParseStrictly(const std::string& text, const std::string& source) {
  if (const std::size_t at = TooDeepAt(text); at != std::string::npos) {
    throw InputError(source, "", TooDeepMessage(text, at));
  }
  DuplicateKeyFinder finder;
  BasicJson doc;
  try {
    doc = BasicJson::parse(text, std::ref(finder));
  } catch (const json::parse_error& e) {
    // nlohmann's message already names line and column; drop its
    // "[json.exception.parse_error.101] " prefix.
    std::string what = e.what();
    const std::size_t bracket = what.find("] ");
    if (bracket != std::string::npos) what = what.substr(bracket + 2);
    throw InputError(source, "", "malformed JSON (byte " + std::to_string(e.byte) + "): " + what);
  } catch (const json::exception& e) {
    ErrorLocator locator;
    json::sax_parse(text, &locator);
    if (locator.overflow) {
      throw InputError(source, locator.path,
                       "the number " + ElideForMessage(locator.token, 40) +
                           " is out of double's range (" + Where(text, locator.byte) + ")");
    }
    throw InputError(source, "", std::string("unreadable JSON: ") + e.what());
  }
  if (!finder.duplicate().empty()) throw InputError(source, finder.duplicate(), "duplicate key");
  return doc;
}

}  // namespace

std::string ReadTextFile(const std::string& file) {
  struct stat st;
  if (::stat(file.c_str(), &st) == 0) {
    // A directory opens on Linux, and reading it fails only later; a device
    // (/dev/zero) may never end.
    if (S_ISDIR(st.st_mode)) throw InputError(file, "", "cannot open file: it is a directory");
    if (S_ISCHR(st.st_mode) || S_ISBLK(st.st_mode)) {
      throw InputError(file, "", "cannot read an input from a device");
    }
  }
  std::ifstream in(file, std::ios::binary);
  if (!in.is_open()) {
    throw InputError(file, "", std::string("cannot open file: ") + std::strerror(errno));
  }
  std::string text{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  if (in.bad()) throw InputError(file, "", "cannot read file");
  return text;
}

json ParseJsonText(const std::string& text, const std::string& source) {
  return ParseStrictly<json>(text, source);
}

nlohmann::ordered_json ParseOrderedJsonText(const std::string& text, const std::string& source) {
  return ParseStrictly<nlohmann::ordered_json>(text, source);
}

json ReadJsonFile(const std::string& file) { return ParseJsonText(ReadTextFile(file), file); }

bool IsValidUtf8(const std::string& text, std::size_t* bad_byte) {
  const auto* p = reinterpret_cast<const unsigned char*>(text.data());
  const std::size_t n = text.size();
  std::size_t i = 0;
  const auto bad = [&](std::size_t at) {
    if (bad_byte) *bad_byte = at;
    return false;
  };
  while (i < n) {
    const unsigned char c = p[i];
    std::size_t length = 0;
    std::uint32_t code = 0, min = 0;
    if (c < 0x80) {
      ++i;
      continue;
    } else if ((c & 0xE0) == 0xC0) {
      length = 2, code = c & 0x1F, min = 0x80;
    } else if ((c & 0xF0) == 0xE0) {
      length = 3, code = c & 0x0F, min = 0x800;
    } else if ((c & 0xF8) == 0xF0) {
      length = 4, code = c & 0x07, min = 0x10000;
    } else {
      return bad(i);
    }
    if (i + length > n) return bad(i);
    for (std::size_t k = 1; k < length; ++k) {
      if ((p[i + k] & 0xC0) != 0x80) return bad(i);
      code = (code << 6) | (p[i + k] & 0x3F);
    }
    // Overlong forms, UTF-16 surrogates and code points beyond U+10FFFF.
    if (code < min || code > 0x10FFFF || (code >= 0xD800 && code <= 0xDFFF)) return bad(i);
    i += length;
  }
  return true;
}

}  // namespace usvdmpc
