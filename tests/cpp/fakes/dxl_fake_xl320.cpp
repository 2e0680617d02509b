#include "fakes/dxl_fake_xl320.hpp"

#include <cstring>

namespace uavarm::testfakes {

uint16_t fake_crc16(const uint8_t* data, size_t len) {
    uint16_t crc = 0;
    for (size_t i = 0; i < len; ++i) {
        crc = static_cast<uint16_t>(crc ^ (data[i] << 8));
        for (int b = 0; b < 8; ++b) {
            crc = (crc & 0x8000) ? static_cast<uint16_t>((crc << 1) ^ 0x8005)
                                 : static_cast<uint16_t>(crc << 1);
        }
    }
    return crc;
}

FakeXl320::FakeXl320(uint8_t servo_id) {
    table_[3] = servo_id;
    table_[4] = 3;     // 1 Mbps
    table_[5] = 250;   // 500 us
    set16(6, 0);
    set16(8, 1023);
    table_[11] = 2;
    table_[12] = 65;
    table_[13] = 60;
    table_[14] = 90;
    set16(15, 1023);
    table_[17] = 2;
    table_[18] = 3;
    table_[29] = 32;
    set16(51, 32);
    power_on();
}

void FakeXl320::power_on() {
    table_[24] = 0;
    table_[50] = 0;
    set16(35, get16(15));
    set16(30, static_cast<uint16_t>(position_ + 0.5f));
}

void FakeXl320::raise_hardware_error(uint8_t bits) {
    table_[50] = static_cast<uint8_t>(table_[50] | bits);
    if (table_[50] & table_[18]) set16(35, 0);  // Shutdown: Torque Limit = 0
}

void FakeXl320::advance_to(uint64_t t_us) {
    if (!started_) {
        started_ = true;
        last_us_ = t_us;
    }
    if (t_us < last_us_) return;  // time never runs backwards for the servo
    const float dt_ms = static_cast<float>(t_us - last_us_) / 1000.0f;
    last_us_ = t_us;
    const float goal = static_cast<float>(get16(30));
    float speed = 0.0f;
    if (table_[24] == 1 && get16(35) > 0) {
        const float step = ticks_per_ms * dt_ms;
        const float err = goal - position_;
        if (err > step) {
            position_ += step;
            speed = ticks_per_ms;
        } else if (err < -step) {
            position_ -= step;
            speed = -ticks_per_ms;
        } else {
            position_ = goal;
        }
    }
    set16(37, static_cast<uint16_t>(position_ + sag_ticks + 0.5f));
    // ticks/ms -> 0.111 rpm units: 1 tick = 0.2933 deg.
    const float rpm = (speed < 0 ? -speed : speed) * 1000.0f * 0.29326f / 360.0f * 60.0f;
    uint16_t raw = static_cast<uint16_t>(rpm / 0.111f + 0.5f);
    if (raw > 1023) raw = 1023;
    if (speed < 0 && raw) raw = static_cast<uint16_t>(raw | 0x400);
    set16(39, raw);
    set16(41, load_raw);
    table_[45] = 74;
    table_[46] = 30;
    table_[49] = speed != 0.0f ? 1 : 0;
}

size_t FakeXl320::status(uint8_t error, const uint8_t* data, size_t n, uint8_t* out,
                         size_t cap) {
    if (table_[50]) error = static_cast<uint8_t>(error | 0x80);
    uint8_t body[80];
    size_t b = 0;
    body[b++] = 0x55;
    body[b++] = error;
    for (size_t i = 0; i < n; ++i) {
        body[b++] = data[i];
        if (data[i] == 0xFD && b >= 3 && body[b - 3] == 0xFF && body[b - 2] == 0xFF)
            body[b++] = 0xFD;
    }
    const size_t total = 7 + b + 2;
    if (total > cap) return 0;
    out[0] = 0xFF;
    out[1] = 0xFF;
    out[2] = 0xFD;
    out[3] = 0x00;
    out[4] = id();
    out[5] = static_cast<uint8_t>((b + 2) & 0xFF);
    out[6] = static_cast<uint8_t>((b + 2) >> 8);
    std::memcpy(out + 7, body, b);
    uint16_t crc = fake_crc16(out, 7 + b);
    if (corrupt_crc || corrupt_next > 0) {
        crc = static_cast<uint16_t>(crc ^ 0x1234);
        if (corrupt_next > 0) --corrupt_next;
    }
    out[7 + b] = static_cast<uint8_t>(crc & 0xFF);
    out[8 + b] = static_cast<uint8_t>(crc >> 8);
    return total;
}

uint8_t FakeXl320::write(uint16_t addr, const uint8_t* data, size_t n) {
    if (addr + n > kTableSize) return 7;
    const bool eeprom = addr < 24;
    if (eeprom && table_[24] == 1) return 7;  // EEPROM locked while torque on
    if (addr <= 2 || (addr >= 37 && addr <= 50)) return 7;  // read-only items
    if (addr == 30 && n >= 2) {
        const uint16_t goal = static_cast<uint16_t>(data[0] | (data[1] << 8));
        if (goal < get16(6) || goal > get16(8)) return 6;  // outside the angle limits
        goal_writes++;
    }
    if (addr <= 24 && addr + n > 24 && table_[24] == 1 && data[24 - addr] == 0)
        torque_off_writes++;
    std::memcpy(table_ + addr, data, n);
    return 0;
}

size_t FakeXl320::handle(const uint8_t* packet, size_t len, uint8_t* out, size_t cap,
                         int& sync_position) {
    sync_position = -1;
    if (len < 10 || packet[0] != 0xFF || packet[1] != 0xFF || packet[2] != 0xFD ||
        packet[3] != 0x00)
        return 0;
    const size_t length = static_cast<size_t>(packet[5] | (packet[6] << 8));
    if (7 + length != len) return 0;
    const uint16_t crc = static_cast<uint16_t>(packet[len - 2] | (packet[len - 1] << 8));
    if (fake_crc16(packet, len - 2) != crc) {
        crc_errors++;
        return 0;
    }
    // Un-stuff instruction + parameters.
    uint8_t body[80];
    size_t b = 0;
    for (size_t i = 7; i < len - 2 && b < sizeof body; ++i) {
        body[b++] = packet[i];
        if (packet[i] == 0xFD && b >= 3 && body[b - 3] == 0xFF && body[b - 2] == 0xFF &&
            i + 1 < len - 2 && packet[i + 1] == 0xFD)
            ++i;
    }
    const uint8_t target = packet[4];
    const bool broadcast = target == 0xFE;
    if (!broadcast && target != id()) return 0;
    if (no_reply) return 0;
    instructions++;
    const uint8_t inst = body[0];
    const uint8_t* p = body + 1;
    const size_t np = b - 1;
    switch (inst) {
        case 0x01: {  // ping
            const uint8_t d[3] = {static_cast<uint8_t>(model & 0xFF),
                                  static_cast<uint8_t>(model >> 8), 30};
            return status(0, d, 3, out, cap);
        }
        case 0x02: {  // read
            if (broadcast || np != 4) return 0;
            if (table_[17] == 0) return 0;  // Status Return Level 0: pings only
            if (drop_reads > 0) {
                --drop_reads;
                return 0;
            }
            const uint16_t addr = static_cast<uint16_t>(p[0] | (p[1] << 8));
            const uint16_t n = static_cast<uint16_t>(p[2] | (p[3] << 8));
            if (addr + n > kTableSize) return status(7, nullptr, 0, out, cap);
            return status(0, table_ + addr, n, out, cap);
        }
        case 0x03: {  // write
            if (np < 3) return 0;
            const uint8_t err =
                write(static_cast<uint16_t>(p[0] | (p[1] << 8)), p + 2, np - 2);
            if (broadcast || table_[17] < 2) return 0;
            return status(err, nullptr, 0, out, cap);
        }
        case 0x08:  // reboot
            reboots++;
            power_on();
            return broadcast ? 0 : status(0, nullptr, 0, out, cap);
        case 0x82: {  // sync read
            if (sync_read_unsupported || np < 5 || table_[17] == 0) return 0;
            sync_reads++;
            const uint16_t addr = static_cast<uint16_t>(p[0] | (p[1] << 8));
            const uint16_t n = static_cast<uint16_t>(p[2] | (p[3] << 8));
            for (size_t i = 4; i < np; ++i) {
                if (p[i] != id()) continue;
                sync_position = static_cast<int>(i - 4);
                if (addr + n > kTableSize) return status(7, nullptr, 0, out, cap);
                return status(0, table_ + addr, n, out, cap);
            }
            return 0;
        }
        case 0x83: {  // sync write
            if (np < 5) return 0;
            const uint16_t addr = static_cast<uint16_t>(p[0] | (p[1] << 8));
            const uint16_t n = static_cast<uint16_t>(p[2] | (p[3] << 8));
            for (size_t i = 4; n > 0 && i + n < np; i += n + 1) {
                if (p[i] == id()) {
                    write(addr, p + i + 1, n);
                    break;
                }
            }
            return 0;
        }
        default:
            return broadcast ? 0 : status(2, nullptr, 0, out, cap);
    }
}

}  // namespace uavarm::testfakes
