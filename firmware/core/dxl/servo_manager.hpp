// Servo manager: boots the XL-320s (ping, inspect, configure where needed, verify), then runs
// the bus cycle
// (goals out by one sync write, present position/speed/load in by one sync read, or by
// per-servo reads when the servos do not answer a sync read), turns missing replies and
// hardware alerts into fault flags, and reacts to a fault by holding or torquing off.
// Nothing blocks: the scheduler calls poll(now_us) at least at its 1 kHz tick (each bus
// transaction then takes one tick; a cycle of goals + read two, so 400 Hz holds); polling
// more often lowers the latency. A cycle starts every cycle_period_us.
#pragma once
#include <cstddef>
#include <cstdint>

#include "core/dxl/joint.hpp"
#include "core/dxl/master.hpp"
#include "hal/servo_bus.hpp"

namespace uavarm::dxl {

// Fault flags, one byte per servo: servo i's flags are (flag << 8 * i).
enum ServoFault : uint32_t {
    kFaultNoReply = 0x01,     // N consecutive cycles without a reply
    kFaultMissing = 0x02,     // not answering the boot pings yet (pending_faults() only)
    kFaultWrongModel = 0x04,  // answered with a model number other than 350
    kFaultOverload = 0x08,    // Hardware Error Status: overload
    kFaultOverheat = 0x10,    // Hardware Error Status: overheating
    kFaultVoltage = 0x20,     // Hardware Error Status: input voltage
    kFaultConfig = 0x40,      // start-up settings did not read back as written
    kFaultStatus = 0x80,      // a status packet reported an instruction error
};
constexpr uint32_t kSevereFaults = kFaultNoReply | kFaultMissing | kFaultWrongModel |
                                   kFaultOverload | kFaultOverheat | kFaultVoltage;
constexpr uint32_t servo_fault(size_t servo, uint32_t flag) { return flag << (8u * servo); }

enum class FaultAction : uint8_t { kHold = 0, kTorqueOff = 1 };

struct ServoManagerConfig {
    uint8_t count = 2;
    JointConfig joint[kMaxServos];
    uint32_t cycle_period_us = 2500;  // 400 Hz
    uint8_t return_delay_reg = 5;     // 2 us units: 10 us
    uint8_t fault_after_misses = 5;  // consecutive cycles without a reply: kFaultNoReply
    // A boot read (inspect, verify, probe) is tried this often (each try with the master's own
    // resend) before it counts as failed: one lost reply is not a fault.
    uint8_t boot_read_attempts = 3;
    // A servo that answers pings but no inspect read is either at Status Return Level 0
    // (answers pings only: it must be configured, torque off first) or just slow (a loaded
    // bus, a late reply). Configuring a slow servo would drop a holding arm, so after the
    // reads fail the servo is pinged: a round whose ping is answered counts toward SRL 0,
    // one whose ping fails too is a slow bus and does not. Rounds back off like the pings
    // (boot_retry_first_us doubling to boot_retry_max_us); the servo is taken for SRL 0 only
    // after this many counted rounds.
    uint8_t boot_silent_rounds = 3;
    // Ping rounds while a servo does not answer (not powered yet): the first retry after
    // this long, each next one after twice the last, at most boot_retry_max_us apart.
    uint32_t boot_retry_first_us = 10000;
    uint32_t boot_retry_max_us = 500000;
    FaultAction fault_action = FaultAction::kHold;
    MasterConfig master;
};

// The arm's two joints with the defaults of uavarm/config.py (joint 2: 8/3 stage about pi).
ServoManagerConfig default_servo_config();

struct BootServo {
    uint8_t id = 0;
    bool answered = false;
    uint16_t model = 0;
    uint8_t firmware = 0;
    uint8_t return_delay_reg = 0;  // read back after configuration
    uint16_t cw_limit = 0;
    uint16_t ccw_limit = 0;
    uint8_t status_return_level = 0;
    // Torque Enable as found (before any write): on after a board reset in flight, when the
    // servo kept holding its last goal.
    bool torque_on = false;
    bool configured = false;  // its settings differed and were written at this boot
};

struct BootReport {
    bool done = false;
    bool sync_read = false;  // the servos answered a sync read
    uint8_t count = 0;
    BootServo servo[kMaxServos];
};

struct JointMeasurement {
    bool valid = false;
    // When this servo was asked (end of the read instruction that it answered): with
    // per-servo reads the two joints are read a transaction apart, each with its own time.
    uint64_t t_us = 0;
    uint16_t tick = 0;
    float angle_rad = 0.0f;
    float rate_rad_s = 0.0f;
    float load = 0.0f;       // signed fraction of stall, CCW positive (the servo's estimate)
    int16_t load_units = 0;  // the same in Present Load units (0.1 % of stall): sums exactly
    float torque_nm = 0.0f;  // that estimate as joint torque
    uint8_t hardware_error = 0;
};

struct Measured {
    uint64_t t_us = 0;  // when the latest read was asked (end of the read instruction)
    uint32_t seq = 0;   // counts completed reads
    JointMeasurement joint[kMaxServos];
};

enum class GoalResult : uint8_t {
    kOk = 0,
    kNotFinite,
    kOutOfLimits,
    kFaulted,
    kNotReady,
    kTorqueOff,
    kBadCount,
};

struct ManagerStats {
    uint32_t cycles = 0;
    uint32_t overruns = 0;       // cycles that started more than one period late
    uint32_t last_cycle_us = 0;  // from the first instruction to the last reply
    uint32_t worst_cycle_us = 0;
    uint32_t missed_replies = 0;
    uint32_t goal_writes = 0;
};

class ServoManager {
public:
    ServoManager(hal::ServoBus& bus, const ServoManagerConfig& config);

    // Takes a new configuration and returns to the state of a manager just constructed with
    // it: off (begin() starts the boot sequence), nothing measured, no faults, torque
    // recorded as off, counters at zero, the master reset. A bus transaction still running
    // is abandoned.
    void reconfigure(const ServoManagerConfig& config);

    // Starts (or restarts) the boot sequence; torque is left off.
    void begin(uint64_t now_us);
    // Runs the boot sequence, then a bus cycle every cycle_period_us.
    void poll(uint64_t now_us);

    // All joints at once, or none: each goal is checked before any is taken.
    GoalResult set_goals(const float* joint_rad, uint8_t count);
    // Torque on first holds the present position, then enables; refused while faulted.
    bool set_torque(bool on);
    void set_led(uint8_t colour_bits);
    // Re-arms after faults: reboots servos that reported hardware errors, then boots again.
    void clear_faults(uint64_t now_us);

    bool ready() const { return phase_ == Phase::kRun; }
    // When poll() next has work: the running transaction's next event, else the next cycle.
    uint64_t next_event_us() const {
        if (waiting_ || master_.busy()) return master_.next_event_us();
        return next_cycle_us_;
    }
    // Torque as commanded since the last boot (false until set_torque(true) took effect,
    // whatever the servos kept from before: see BootServo::torque_on).
    bool torque_on() const { return torque_on_; }
    bool motion_blocked() const { return (faults_ & severe_mask()) != 0; }
    // Latched faults (until clear_faults() or a new boot).
    uint32_t faults() const { return faults_; }
    // Conditions that are being waited out, not latched: kFaultMissing for each servo that
    // did not answer the last boot ping round (the boot keeps pinging it).
    uint32_t pending_faults() const;
    // Ping rounds that found a servo missing, since reconfigure(); and the wait before the
    // next round (0 while no retry is pending).
    uint32_t boot_retries() const { return boot_retries_; }
    uint32_t boot_retry_delay_us() const { return retry_delay_us_; }
    // Inspect rounds retried because a servo did not answer its reads (see
    // ServoManagerConfig::boot_silent_rounds), since reconfigure().
    uint32_t boot_inspect_retries() const { return inspect_retries_; }
    const Measured& measured() const { return measured_; }
    const BootReport& boot_report() const { return boot_; }
    const ManagerStats& stats() const { return stats_; }
    const Master& master() const { return master_; }
    const ServoManagerConfig& config() const { return config_; }

private:
    enum class Phase : uint8_t {
        kOff, kReboot, kPing, kInspect, kConfigure, kVerify, kProbe, kRun
    };
    enum class Step : uint8_t {
        kNone,
        kTorque,
        kLed,
        kReaction,
        kGoals,
        kRead,
        kHwError,
        kDone,
    };

    uint32_t severe_mask() const;
    void raise(size_t servo, uint32_t flag);
    void start_boot(uint64_t now_us);
    bool issue_boot(uint64_t now_us);
    void finish_boot_txn(uint64_t now_us);
    void start_cycle(uint64_t now_us);
    bool issue_cycle(uint64_t now_us);
    void finish_cycle_txn(uint64_t now_us);
    bool hold_present(uint64_t now_us);
    bool write_byte_all(uint16_t address, uint8_t value, uint64_t now_us);
    // The same to the servos that need configuring only.
    bool write_byte_config(uint16_t address, uint8_t value, uint64_t now_us);
    // A boot read failed: true once it has failed boot_read_attempts times in a row.
    bool boot_read_exhausted();
    // The next boot round waits retry_delay_us_ (first, then doubling to the maximum).
    void back_off(uint64_t now_us);
    // The inspected servo's reads failed, then its ping ended (answered or not).
    void finish_inspect_ping(uint8_t servo, bool answered, uint64_t now_us);
    // Takes the settings block of an inspect or verify read into the boot report.
    void take_settings(uint8_t servo, const Reply& rep);
    void take_state(size_t servo, const Reply& r);
    void note_missing(size_t servo);
    void note_error(size_t servo, uint8_t error);
    uint8_t present_ids(uint8_t* ids, uint8_t* index) const;

    // reconfigure() sets every member below: a new one goes there too.
    ServoManagerConfig config_;
    Master master_;
    Phase phase_ = Phase::kOff;
    Step step_ = Step::kNone;
    uint8_t sub_ = 0;       // servo index or sub-step within a phase/step
    uint8_t attempts_ = 0;  // failed tries of the current boot read
    bool waiting_ = false;  // a master transaction is running
    uint64_t next_cycle_us_ = 0;
    uint64_t cycle_start_us_ = 0;

    BootReport boot_;
    Measured measured_;
    ManagerStats stats_;
    uint32_t faults_ = 0;
    uint8_t misses_[kMaxServos] = {};
    bool alert_[kMaxServos] = {};
    uint8_t reboot_mask_ = 0;
    uint8_t config_mask_ = 0;  // servos whose settings must be written at this boot
    uint32_t boot_retries_ = 0;
    uint32_t retry_delay_us_ = 0;
    bool inspect_ping_ = false;     // the inspected servo's reads failed: ping it
    bool inspect_unheard_ = false;  // ... and that ping failed too (pending kFaultMissing)
    uint8_t silent_rounds_ = 0;     // counted rounds of the inspected servo (pings answered)
    uint32_t inspect_retries_ = 0;

    uint16_t goal_tick_[kMaxServos] = {};
    bool goals_dirty_ = false;
    bool torque_on_ = false;
    bool torque_request_ = false;
    bool torque_pending_ = false;
    uint8_t led_ = 0;
    bool led_pending_ = false;
    bool reaction_pending_ = false;
};

}  // namespace uavarm::dxl
