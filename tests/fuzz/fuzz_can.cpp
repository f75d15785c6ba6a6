// libFuzzer target: wtp::fuzz::run_can (see fuzz_harness.hpp); an invariant violation aborts.
#include <cstdio>
#include <cstdlib>

#include "fuzz_harness.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (const char* e = wtp::fuzz::run_can(data, size)) {
    std::fprintf(stderr, "fuzz_can: invariant violated: %s\n", e);
    std::abort();
  }
  return 0;
}
