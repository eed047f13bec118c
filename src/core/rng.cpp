#include "core/rng.h"

#include <stdexcept>
#include <string>

namespace pgvar {

void ThrowIndexOutOfRange(uint64_t replicate, uint64_t episode) {
  throw std::out_of_range("Stream: replicate " + std::to_string(replicate) + " or episode " +
                          std::to_string(episode) + " does not fit the 32-bit counter");
}

}  // namespace pgvar
