// COPIED by uavarm.protocol.codegen from protocol/runtime/wire.hpp: edit that file.
// Recopy with `make protocol`; tests fail while this copy is stale.
// Little-endian field access for the generated codec (uavarm_protocol.hpp), independent of
// the host's byte order and alignment. A real source: `make protocol` copies it next to the
// generated header as uavarm_wire.hpp; edit this file, never the copy.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstring>

namespace uavarm::proto::wire {

inline void put_u8(uint8_t* p, uint8_t v) { p[0] = v; }
inline void put_u16(uint8_t* p, uint16_t v) {
    p[0] = static_cast<uint8_t>(v);
    p[1] = static_cast<uint8_t>(v >> 8);
}
inline void put_u32(uint8_t* p, uint32_t v) {
    p[0] = static_cast<uint8_t>(v);
    p[1] = static_cast<uint8_t>(v >> 8);
    p[2] = static_cast<uint8_t>(v >> 16);
    p[3] = static_cast<uint8_t>(v >> 24);
}
inline void put_i8(uint8_t* p, int8_t v) { put_u8(p, static_cast<uint8_t>(v)); }
inline void put_i16(uint8_t* p, int16_t v) { put_u16(p, static_cast<uint16_t>(v)); }
inline void put_i32(uint8_t* p, int32_t v) { put_u32(p, static_cast<uint32_t>(v)); }
inline void put_f32(uint8_t* p, float v) {
    uint32_t u = 0;
    std::memcpy(&u, &v, sizeof u);
    put_u32(p, u);
}
inline uint8_t get_u8(const uint8_t* p) { return p[0]; }
inline uint16_t get_u16(const uint8_t* p) {
    return static_cast<uint16_t>(p[0] | (static_cast<uint16_t>(p[1]) << 8));
}
inline uint32_t get_u32(const uint8_t* p) {
    return static_cast<uint32_t>(p[0]) | (static_cast<uint32_t>(p[1]) << 8) |
           (static_cast<uint32_t>(p[2]) << 16) | (static_cast<uint32_t>(p[3]) << 24);
}
// Two's complement reinterpretation (well defined through memcpy).
inline int8_t get_i8(const uint8_t* p) {
    const uint8_t u = get_u8(p);
    int8_t v = 0;
    std::memcpy(&v, &u, sizeof v);
    return v;
}
inline int16_t get_i16(const uint8_t* p) {
    const uint16_t u = get_u16(p);
    int16_t v = 0;
    std::memcpy(&v, &u, sizeof v);
    return v;
}
inline int32_t get_i32(const uint8_t* p) {
    const uint32_t u = get_u32(p);
    int32_t v = 0;
    std::memcpy(&v, &u, sizeof v);
    return v;
}
inline float get_f32(const uint8_t* p) {
    const uint32_t u = get_u32(p);
    float v = 0.0f;
    std::memcpy(&v, &u, sizeof v);
    return v;
}

// Arrays of n elements, packed (one loop per element type, shared by every array field).
inline void put_u8s(uint8_t* p, const uint8_t* v, size_t n) {
    for (size_t i = 0; i < n; ++i, p += sizeof(v[0])) put_u8(p, v[i]);
}
inline void put_u16s(uint8_t* p, const uint16_t* v, size_t n) {
    for (size_t i = 0; i < n; ++i, p += sizeof(v[0])) put_u16(p, v[i]);
}
inline void put_u32s(uint8_t* p, const uint32_t* v, size_t n) {
    for (size_t i = 0; i < n; ++i, p += sizeof(v[0])) put_u32(p, v[i]);
}
inline void put_i8s(uint8_t* p, const int8_t* v, size_t n) {
    for (size_t i = 0; i < n; ++i, p += sizeof(v[0])) put_i8(p, v[i]);
}
inline void put_i16s(uint8_t* p, const int16_t* v, size_t n) {
    for (size_t i = 0; i < n; ++i, p += sizeof(v[0])) put_i16(p, v[i]);
}
inline void put_i32s(uint8_t* p, const int32_t* v, size_t n) {
    for (size_t i = 0; i < n; ++i, p += sizeof(v[0])) put_i32(p, v[i]);
}
inline void put_f32s(uint8_t* p, const float* v, size_t n) {
    for (size_t i = 0; i < n; ++i, p += sizeof(v[0])) put_f32(p, v[i]);
}
inline void get_u8s(const uint8_t* p, uint8_t* v, size_t n) {
    for (size_t i = 0; i < n; ++i, p += sizeof(v[0])) v[i] = get_u8(p);
}
inline void get_u16s(const uint8_t* p, uint16_t* v, size_t n) {
    for (size_t i = 0; i < n; ++i, p += sizeof(v[0])) v[i] = get_u16(p);
}
inline void get_u32s(const uint8_t* p, uint32_t* v, size_t n) {
    for (size_t i = 0; i < n; ++i, p += sizeof(v[0])) v[i] = get_u32(p);
}
inline void get_i8s(const uint8_t* p, int8_t* v, size_t n) {
    for (size_t i = 0; i < n; ++i, p += sizeof(v[0])) v[i] = get_i8(p);
}
inline void get_i16s(const uint8_t* p, int16_t* v, size_t n) {
    for (size_t i = 0; i < n; ++i, p += sizeof(v[0])) v[i] = get_i16(p);
}
inline void get_i32s(const uint8_t* p, int32_t* v, size_t n) {
    for (size_t i = 0; i < n; ++i, p += sizeof(v[0])) v[i] = get_i32(p);
}
inline void get_f32s(const uint8_t* p, float* v, size_t n) {
    for (size_t i = 0; i < n; ++i, p += sizeof(v[0])) v[i] = get_f32(p);
}

}  // namespace uavarm::proto::wire
