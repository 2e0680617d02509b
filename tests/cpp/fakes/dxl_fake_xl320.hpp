// A fake XL-320 for the Dynamixel tests: it parses real instruction packets (its own CRC and
// un-stuffing, independent of firmware/core/dxl), keeps a control table, moves toward its
// goal, and answers with real status packets. Faults are injected through the public flags.
#pragma once
#include <cstddef>
#include <cstdint>

namespace uavarm::testfakes {

class FakeXl320 {
public:
    static constexpr size_t kTableSize = 53;

    explicit FakeXl320(uint8_t id);

    // Executes one instruction packet that has fully arrived. Returns the status packet
    // length written to out (0 = silent). For a sync read, sync_position is set to this
    // servo's place in the ID list (-1 otherwise).
    size_t handle(const uint8_t* packet, size_t len, uint8_t* out, size_t cap,
                  int& sync_position);
    // Moves the horn toward the goal at ticks_per_ms while torque is on.
    void advance_to(uint64_t t_us);

    uint8_t id() const { return table_[3]; }
    uint16_t get16(uint16_t addr) const {
        return static_cast<uint16_t>(table_[addr] | (table_[addr + 1] << 8));
    }
    uint8_t get8(uint16_t addr) const { return table_[addr]; }
    void set16(uint16_t addr, uint16_t v) {
        table_[addr] = static_cast<uint8_t>(v & 0xFF);
        table_[addr + 1] = static_cast<uint8_t>(v >> 8);
    }
    void set8(uint16_t addr, uint8_t v) { table_[addr] = v; }
    uint32_t return_delay_us() const { return 2u * table_[5]; }

    // Injectable behaviour.
    bool no_reply = false;
    bool corrupt_crc = false;        // every reply has a wrong CRC
    int corrupt_next = 0;            // only the next N replies have a wrong CRC
    bool sync_read_unsupported = false;  // stays silent on Sync Read
    int drop_reads = 0;              // stays silent on the next N Read instructions
    uint16_t model = 350;
    uint16_t load_raw = 0;           // Present Load to report
    float ticks_per_ms = 2.0f;
    float sag_ticks = 0.0f;          // the horn hangs this far off the goal (a held load)

    // Raises a hardware error as the servo would: alert bit on every status, Shutdown.
    void raise_hardware_error(uint8_t bits);

    // What the servo saw.
    uint32_t instructions = 0;
    uint32_t crc_errors = 0;
    uint32_t goal_writes = 0;
    uint32_t sync_reads = 0;
    uint32_t reboots = 0;
    uint32_t torque_off_writes = 0;  // writes that turned torque off while it was on

private:
    size_t status(uint8_t error, const uint8_t* data, size_t n, uint8_t* out, size_t cap);
    uint8_t write(uint16_t addr, const uint8_t* data, size_t n);
    void power_on();

    uint8_t table_[kTableSize] = {};
    float position_ = 512.0f;
    uint64_t last_us_ = 0;
    bool started_ = false;
};

// The same CRC-16 (poly 0x8005), written bit by bit.
uint16_t fake_crc16(const uint8_t* data, size_t len);

}  // namespace uavarm::testfakes
