// A named contiguous range of a policy's parameter vector: a network's layer0.W, layer0.b, ...,
// log_std. The sweep reports the variance block by block (variance.by_block).
#pragma once

#include <string>

namespace pgvar {

struct ParamBlock {
  std::string name;
  int begin = 0;
  int size = 0;
};

}  // namespace pgvar
