// Strict JSON reading, for every document the tool reads (scenarios, sweeps,
// searches, summaries, trials lines): malformed text, nesting too deep, a
// number out of double's range and a duplicated key are InputErrors.
#pragma once

#include <cstddef>
#include <string>

#include <nlohmann/json.hpp>

#include "usvdmpc/base/errors.h"

namespace usvdmpc {

// The deepest nesting of lists and objects a document may have. The deepest
// document the tool reads (a summary's cell state, a sweep grid of fault
// lists) goes about 8 levels down; nlohmann copies, compares and writes
// documents recursively, so a file nested 150,000 levels deep would overflow
// the stack wherever it is copied: it is refused when it is parsed.
inline constexpr int kMaxJsonDepth = 64;

// Parses JSON text strictly: malformed JSON, a number literal out of
// double's range (1e999), nesting deeper than kMaxJsonDepth and a duplicated
// key are InputErrors naming `source`, with the line and byte where the text
// is malformed or the JSON path of the number or key.
nlohmann::json ParseJsonText(const std::string& text, const std::string& source);
// The same, keeping the keys in the text's order (sweep files).
nlohmann::ordered_json ParseOrderedJsonText(const std::string& text, const std::string& source);

// Reads and parses a JSON file (ParseJsonText); a missing file, a directory
// or malformed JSON is an InputError (the path is "" for a whole-document
// problem).
nlohmann::json ReadJsonFile(const std::string& file);

// The bytes of a file; InputError when it is missing, a directory or
// unreadable.
std::string ReadTextFile(const std::string& file);

// True when `text` is valid UTF-8 (JSON strings must be); otherwise sets
// *bad_byte (0-based) to the first byte that is not.
bool IsValidUtf8(const std::string& text, std::size_t* bad_byte = nullptr);

}  // namespace usvdmpc
