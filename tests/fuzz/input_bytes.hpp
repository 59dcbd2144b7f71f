#pragma once
// Takes typed values off a fuzzer input, front to back; zeros once it runs out. (Like clang's
// FuzzedDataProvider, which the gcc builds that replay the corpora do not have.)
#include <cstdint>
#include <cstring>
#include <string>

namespace cstr::fuzz {

class InputBytes {
 public:
  InputBytes(const uint8_t* data, size_t size) : p_(data), n_(size) {}
  uint8_t byte() {
    if (n_ == 0) return 0;
    --n_;
    return *p_++;
  }
  template <class T>
  T value() {
    T v{};
    const size_t k = n_ < sizeof v ? n_ : sizeof v;
    std::memcpy(&v, p_, k);
    p_ += k;
    n_ -= k;
    return v;
  }
  std::string text(size_t max) {
    size_t len = byte();
    if (len > max) len = max;
    if (len > n_) len = n_;
    std::string s(reinterpret_cast<const char*>(p_), len);
    p_ += len;
    n_ -= len;
    return s;
  }
  [[nodiscard]] size_t left() const noexcept { return n_; }

 private:
  const uint8_t* p_;
  size_t n_;
};

}  // namespace cstr::fuzz
