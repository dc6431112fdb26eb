#pragma once
// Atomic file writes: the content goes to a temporary file beside the target, is flushed to disk,
// then renamed over the target, so a reader (or a run killed mid-write) sees either the old file or
// the complete new one, never half of it.
#include <cstdint>
#include <filesystem>
#include <functional>
#include <string_view>

namespace gg {

// Calls `write(tmp)` to fill the temporary file `tmp`, then renames it to `path`. On an exception
// the temporary file is removed and the exception propagates; `path` is untouched.
void writeAtomically(const std::filesystem::path &path, const std::function<void(const std::filesystem::path &tmp)> &write);
void writeTextAtomically(const std::filesystem::path &path, std::string_view text);

// Removes the temporary files that writeAtomically leaves in `dir` (not below it) when the process
// is killed mid-write ("NAME.tmp.PID"); the targets themselves are whole or absent. Returns how many.
int removeAtomicLeftovers(const std::filesystem::path &dir);

}  // namespace gg
