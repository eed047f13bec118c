#include "cli/quiet.h"

#include <atomic>

namespace pgvar {
namespace {
std::atomic<bool> quiet{false};  // set once by the command line, read from any thread
}  // namespace

bool Quiet() { return quiet.load(std::memory_order_relaxed); }
void SetQuiet(bool q) { quiet.store(q, std::memory_order_relaxed); }

}  // namespace pgvar
