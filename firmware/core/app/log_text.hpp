// A LOG line built from pieces without printf (no heap, no locale, bounded): fixed text,
// decimal and hexadecimal numbers, truncated at the LOG frame's text size.
#pragma once

#include <cstddef>
#include <cstdint>

#include "uavarm_protocol.hpp"

namespace uavarm::app {

class LogText {
public:
    LogText& add(const char* s) {
        for (size_t i = 0; s[i] != '\0' && len_ < kCap; ++i) buf_[len_++] = s[i];
        buf_[len_] = '\0';
        return *this;
    }
    LogText& num(uint32_t v) {
        char d[10];
        int n = 0;
        do {
            d[n++] = static_cast<char>('0' + v % 10u);
            v /= 10u;
        } while (v != 0 && n < 10);
        while (n > 0 && len_ < kCap) buf_[len_++] = d[--n];
        buf_[len_] = '\0';
        return *this;
    }
    LogText& hex(uint32_t v, int digits) {
        static const char kHex[] = "0123456789abcdef";
        add("0x");
        for (int i = digits - 1; i >= 0 && len_ < kCap; --i)
            buf_[len_++] = kHex[(v >> (4 * i)) & 0xFu];
        buf_[len_] = '\0';
        return *this;
    }
    const char* c_str() const { return buf_; }

private:
    static constexpr size_t kCap = proto::kLogTextBytes;
    char buf_[kCap + 1] = {};
    size_t len_ = 0;
};

}  // namespace uavarm::app
