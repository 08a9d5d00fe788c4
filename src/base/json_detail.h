// The strict JSON reading's internals that the scenario path grammar shares
// (not installed): JSON paths as messages write them ("a.b[2]"), the nesting
// check that runs before any parser, and the pass that locates a number out
// of double's range.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace usvdmpc::internal {

using json = nlohmann::json;

inline std::string Child(const std::string& path, const std::string& key) {
  return path.empty() ? key : path + "." + key;
}

inline std::string Element(const std::string& path, std::size_t index) {
  return path + "[" + std::to_string(index) + "]";
}

// The byte (0-based) where lists and objects first nest deeper than
// kMaxJsonDepth, or npos. Brackets inside strings do not count. It runs
// before the parser, so that nothing is built from such a text.
std::size_t TooDeepAt(const std::string& text);

// "lists and objects nested deeper than kMaxJsonDepth levels (line L, byte B)",
// with the number.
std::string TooDeepMessage(const std::string& text, std::size_t at);

// A SAX reader that only locates the first error: nlohmann reports a number
// literal beyond double's range (1e999) as out_of_range.406, which carries
// neither the position nor the JSON path; this pass finds both.
class ErrorLocator : public nlohmann::json_sax<json> {
 public:
  bool null() override { return Value(); }
  bool boolean(bool) override { return Value(); }
  bool number_integer(number_integer_t) override { return Value(); }
  bool number_unsigned(number_unsigned_t) override { return Value(); }
  bool number_float(number_float_t, const string_t&) override { return Value(); }
  bool string(string_t&) override { return Value(); }
  bool binary(binary_t&) override { return Value(); }
  bool start_object(std::size_t) override {
    Value();
    frames_.push_back({true, {}, 0});
    return true;
  }
  bool key(string_t& k) override {
    frames_.back().key = k;
    return true;
  }
  bool end_object() override {
    frames_.pop_back();
    return true;
  }
  bool start_array(std::size_t) override {
    Value();
    frames_.push_back({false, {}, 0});
    return true;
  }
  bool end_array() override {
    frames_.pop_back();
    return true;
  }
  bool parse_error(std::size_t position,
                   const std::string& last_token,
                   const nlohmann::detail::exception& e) override {
    found = true;
    overflow = e.id == 406;
    // `position` counts the characters read, the token's included: the
    // byte reported is the token's first.
    byte = position > last_token.size() ? position - last_token.size() : 0;
    token = last_token;
    // The value being read when the error came: its key, or the index after
    // the last element counted.
    for (std::size_t i = 0; i < frames_.size(); ++i) {
      const Frame& f = frames_[i];
      const bool innermost = i + 1 == frames_.size();
      path = f.is_object ? Child(path, f.key) : Element(path, innermost ? f.count : f.count - 1);
    }
    return false;
  }

  bool found = false, overflow = false;
  std::size_t byte = 0;
  std::string token, path;

 private:
  struct Frame {
    bool is_object;
    std::string key;
    std::size_t count;
  };
  bool Value() {
    if (!frames_.empty() && !frames_.back().is_object) ++frames_.back().count;
    return true;
  }
  std::vector<Frame> frames_;
};

}  // namespace usvdmpc::internal
