// Replays a fuzz target's seed corpus (fuzz/corpus/<target>/) through the target in
// the ordinary gcc builds, release and sanitizer: every seed, including the inputs
// that once found a bug, must keep passing the target's invariants. An invariant
// that breaks aborts this test with the file named on stderr; the libFuzzer runs
// themselves are fuzz/run-bounded.sh.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size);

namespace {

TEST(HEXAPOD_FUZZ_SUITE, EverySeedKeepsTheInvariants) {
  const std::filesystem::path dir = std::filesystem::path(HEXAPOD_SOURCE_DIR) / "fuzz" / "corpus" / HEXAPOD_FUZZ_TARGET;
  ASSERT_TRUE(std::filesystem::is_directory(dir)) << dir;
  std::vector<std::filesystem::path> seeds;
  for (const auto& entry : std::filesystem::directory_iterator(dir))
    if (entry.is_regular_file()) seeds.push_back(entry.path());
  std::sort(seeds.begin(), seeds.end());
  ASSERT_GE(seeds.size(), 5u) << "a seed corpus should hold a few meaningful inputs";
  for (const auto& seed : seeds) {
    std::ifstream in(seed, std::ios::binary);
    const std::vector<char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    std::fprintf(stderr, "seed %s (%zu bytes)\n", seed.filename().c_str(), bytes.size());
    EXPECT_EQ(LLVMFuzzerTestOneInput(reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size()), 0) << seed;
  }
}

// The empty input and a lone byte of each value reach every target's edge cases.
TEST(HEXAPOD_FUZZ_SUITE, EmptyAndSingleByteInputs) {
  EXPECT_EQ(LLVMFuzzerTestOneInput(nullptr, 0), 0);
  for (int b = 0; b < 256; ++b) {
    const auto byte = static_cast<std::uint8_t>(b);
    EXPECT_EQ(LLVMFuzzerTestOneInput(&byte, 1), 0) << b;
  }
}

}  // namespace
