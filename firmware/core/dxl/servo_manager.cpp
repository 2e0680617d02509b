#include "core/dxl/servo_manager.hpp"

#include "core/dxl/protocol.hpp"

namespace uavarm::dxl {
namespace {

// After a Reboot instruction the servo needs time before it answers again (the e-manual
// gives no figure; the boot pings retry on top of this).
constexpr uint32_t kRebootWaitUs = 300000;
// Start-up block read to inspect (before any write) and to verify (after the writes):
// Return Delay Time (5) .. Torque Enable (24).
constexpr uint16_t kVerifyAddr = xl320::kAddrReturnDelay;
constexpr uint16_t kVerifyLen = xl320::kAddrTorqueEnable - xl320::kAddrReturnDelay + 1;
// Per-cycle read: Present Position, Present Speed, Present Load.
constexpr uint16_t kStateAddr = xl320::kAddrPresentPosition;
constexpr uint16_t kStateLen = 6;

uint16_t u16(const uint8_t* p) { return static_cast<uint16_t>(p[0] | (p[1] << 8)); }

}  // namespace

ServoManagerConfig default_servo_config() {
    ServoManagerConfig c;
    c.count = 2;
    // The arm's joints with the schema's defaults (joint 2: 300 deg of servo travel through
    // the 8/3 stage, 112.5 deg of joint travel about pi).
    const arm::ArmParams arm;
    c.joint[0] = arm.joint1;
    c.joint[1] = arm.joint2;
    return c;
}

ServoManager::ServoManager(hal::ServoBus& bus, const ServoManagerConfig& config)
    : master_(bus, config.master) {
    reconfigure(config);
}

void ServoManager::reconfigure(const ServoManagerConfig& config) {
    config_ = config;
    if (config_.count > kMaxServos) config_.count = kMaxServos;
    master_.reset(config_.master);
    phase_ = Phase::kOff;
    step_ = Step::kNone;
    sub_ = 0;
    attempts_ = 0;
    waiting_ = false;
    next_cycle_us_ = 0;
    cycle_start_us_ = 0;
    boot_ = BootReport{};
    measured_ = Measured{};
    stats_ = ManagerStats{};
    faults_ = 0;
    for (auto& m : misses_) m = 0;
    for (auto& a : alert_) a = false;
    reboot_mask_ = 0;
    config_mask_ = 0;
    boot_retries_ = 0;
    retry_delay_us_ = 0;
    inspect_ping_ = false;
    inspect_unheard_ = false;
    silent_rounds_ = 0;
    inspect_retries_ = 0;
    for (auto& t : goal_tick_) t = 0;
    goals_dirty_ = false;
    torque_on_ = false;
    torque_request_ = false;
    torque_pending_ = false;
    led_ = 0;
    led_pending_ = false;
    reaction_pending_ = false;
}

uint32_t ServoManager::severe_mask() const {
    uint32_t m = 0;
    for (size_t i = 0; i < config_.count; ++i) m |= servo_fault(i, kSevereFaults);
    return m;
}

uint32_t ServoManager::pending_faults() const {
    // A servo that answered the boot pings, then fell silent while it was inspected.
    if (phase_ == Phase::kInspect && inspect_unheard_) {
        uint8_t ids[kMaxServos];
        uint8_t index[kMaxServos];
        const uint8_t n = present_ids(ids, index);
        return sub_ < n ? servo_fault(index[sub_], kFaultMissing) : 0;
    }
    // Only once a whole round went unanswered, and only while the boot is still pinging.
    if (phase_ != Phase::kPing || boot_retries_ == 0 || retry_delay_us_ == 0) return 0;
    uint32_t f = 0;
    for (uint8_t i = 0; i < config_.count; ++i)
        if (!boot_.servo[i].answered) f |= servo_fault(i, kFaultMissing);
    return f;
}

void ServoManager::raise(size_t servo, uint32_t flag) {
    const bool was_blocked = motion_blocked();
    faults_ |= servo_fault(servo, flag);
    if (!was_blocked && motion_blocked()) {
        reaction_pending_ = true;
        goals_dirty_ = false;
    }
}

uint8_t ServoManager::present_ids(uint8_t* ids, uint8_t* index) const {
    uint8_t n = 0;
    for (uint8_t i = 0; i < config_.count; ++i) {
        const BootServo& s = boot_.servo[i];
        if (!s.answered || s.model != xl320::kModelNumber) continue;
        ids[n] = s.id;
        index[n] = i;
        ++n;
    }
    return n;
}

// ---------------------------------------------------------------- boot
//
// Ping every servo; a round with one missing waits (10 ms, doubling to 500 ms) and pings the
// missing ones again, for as long as it takes (a servo powered after the board). Inspect each
// servo's settings block before writing anything: a servo that kept its settings (EEPROM) from
// an earlier boot is left alone, torque included, so a board reset in flight never drops the
// arm; only a servo whose settings differ (factory defaults, a replaced servo) gets torque off
// (the EEPROM is locked while torque is on), the writes and a verify read. Then one sync read
// probes whether the servos answer sync reads. Every boot read is tried boot_read_attempts
// times before it counts as failed. A servo whose inspect reads fail is not configured at
// once: a slow reply is no reason to turn a holding servo's torque off (see
// ServoManagerConfig::boot_silent_rounds).

void ServoManager::begin(uint64_t now_us) {
    faults_ = 0;
    reboot_mask_ = 0;
    start_boot(now_us);
}

void ServoManager::clear_faults(uint64_t now_us) {
    reboot_mask_ = 0;
    for (uint8_t i = 0; i < config_.count; ++i) {
        const uint32_t hw = kFaultOverload | kFaultOverheat | kFaultVoltage;
        if (faults_ & servo_fault(i, hw))
            reboot_mask_ = static_cast<uint8_t>(reboot_mask_ | (1u << i));
    }
    faults_ = 0;
    start_boot(now_us);
}

void ServoManager::start_boot(uint64_t now_us) {
    boot_ = BootReport{};
    boot_.count = config_.count;
    for (uint8_t i = 0; i < config_.count; ++i) boot_.servo[i].id = config_.joint[i].servo_id;
    measured_ = Measured{};
    for (auto& m : misses_) m = 0;
    for (auto& a : alert_) a = false;
    torque_on_ = false;
    torque_pending_ = false;
    goals_dirty_ = false;
    reaction_pending_ = false;
    config_mask_ = 0;
    retry_delay_us_ = 0;
    inspect_ping_ = false;
    inspect_unheard_ = false;
    silent_rounds_ = 0;
    // Until the servos are known to be configured they may answer after their default 500 us.
    master_.set_return_delay_us(config_.master.return_delay_us);
    phase_ = reboot_mask_ ? Phase::kReboot : Phase::kPing;
    sub_ = 0;
    attempts_ = 0;
    next_cycle_us_ = now_us;
    waiting_ = false;
}

bool ServoManager::write_byte_all(uint16_t address, uint8_t value, uint64_t now_us) {
    uint8_t ids[kMaxServos];
    uint8_t index[kMaxServos];
    const uint8_t n = present_ids(ids, index);
    if (n == 0) return false;
    uint8_t data[kMaxServos];
    for (uint8_t k = 0; k < n; ++k) data[k] = value;
    return master_.sync_write(address, 1, ids, data, n, now_us);
}

bool ServoManager::write_byte_config(uint16_t address, uint8_t value, uint64_t now_us) {
    uint8_t ids[kMaxServos];
    uint8_t index[kMaxServos];
    const uint8_t n = present_ids(ids, index);
    uint8_t sel[kMaxServos];
    uint8_t data[kMaxServos];
    uint8_t m = 0;
    for (uint8_t k = 0; k < n; ++k) {
        if (!(config_mask_ & (1u << index[k]))) continue;
        sel[m] = ids[k];
        data[m] = value;
        ++m;
    }
    return m > 0 && master_.sync_write(address, 1, sel, data, m, now_us);
}

bool ServoManager::boot_read_exhausted() {
    if (++attempts_ < config_.boot_read_attempts) return false;
    attempts_ = 0;
    return true;
}

void ServoManager::back_off(uint64_t now_us) {
    retry_delay_us_ = retry_delay_us_ == 0 ? config_.boot_retry_first_us : 2u * retry_delay_us_;
    if (retry_delay_us_ > config_.boot_retry_max_us) retry_delay_us_ = config_.boot_retry_max_us;
    next_cycle_us_ = now_us + retry_delay_us_;
}

void ServoManager::finish_inspect_ping(uint8_t servo, bool answered, uint64_t now_us) {
    inspect_ping_ = false;
    inspect_unheard_ = !answered;
    // Silent to reads while answering a ping: one more sign of Status Return Level 0. Silent
    // to both: a slow bus or a servo gone, never a reason to configure it.
    if (answered && ++silent_rounds_ >= config_.boot_silent_rounds) {
        config_mask_ = static_cast<uint8_t>(config_mask_ | (1u << servo));
        silent_rounds_ = 0;
        retry_delay_us_ = 0;
        ++sub_;
        return;
    }
    inspect_retries_++;
    back_off(now_us);
}

void ServoManager::take_settings(uint8_t servo, const Reply& rep) {
    BootServo& s = boot_.servo[servo];
    s.return_delay_reg = rep.data[0];
    s.cw_limit = u16(rep.data + (xl320::kAddrCwAngleLimit - kVerifyAddr));
    s.ccw_limit = u16(rep.data + (xl320::kAddrCcwAngleLimit - kVerifyAddr));
    s.status_return_level = rep.data[xl320::kAddrStatusReturnLevel - kVerifyAddr];
    note_error(servo, rep.error);
}

bool ServoManager::issue_boot(uint64_t now_us) {
    uint8_t ids[kMaxServos];
    uint8_t index[kMaxServos];
    const uint8_t n = present_ids(ids, index);
    switch (phase_) {
        case Phase::kReboot:
            while (sub_ < config_.count && !(reboot_mask_ & (1u << sub_))) ++sub_;
            if (sub_ < config_.count)
                return master_.reboot(config_.joint[sub_].servo_id, now_us);
            if (now_us < next_cycle_us_) return false;  // waiting for the servos to boot
            phase_ = Phase::kPing;
            sub_ = 0;
            return issue_boot(now_us);
        case Phase::kPing: {
            if (now_us < next_cycle_us_) return false;  // backing off between rounds
            while (sub_ < config_.count && boot_.servo[sub_].answered) ++sub_;
            if (sub_ < config_.count) return master_.ping(config_.joint[sub_].servo_id, now_us);
            bool all = true;
            for (uint8_t i = 0; i < config_.count; ++i) all = all && boot_.servo[i].answered;
            if (!all) {
                // Not powered yet, or not connected: ping the missing ones again later.
                boot_retries_++;
                back_off(now_us);
                sub_ = 0;
                return false;
            }
            retry_delay_us_ = 0;
            phase_ = Phase::kInspect;
            sub_ = 0;
            attempts_ = 0;
            return issue_boot(now_us);
        }
        case Phase::kInspect:
            if (now_us < next_cycle_us_) return false;  // backing off a silent servo
            if (sub_ < n && inspect_ping_) return master_.ping(ids[sub_], now_us);
            if (sub_ < n) return master_.read(ids[sub_], kVerifyAddr, kVerifyLen, now_us);
            phase_ = config_mask_ != 0 ? Phase::kConfigure : Phase::kProbe;
            sub_ = 0;
            attempts_ = 0;
            if (config_mask_ == 0) master_.set_return_delay_us(2u * config_.return_delay_reg);
            return issue_boot(now_us);
        case Phase::kConfigure:
            // Sync writes (no replies) to the servos that need them: torque off (unlocks the
            // EEPROM), return delay, status return level 2 (a status for every instruction).
            if (sub_ == 0) return write_byte_config(xl320::kAddrTorqueEnable, 0, now_us);
            if (sub_ == 1)
                return write_byte_config(xl320::kAddrReturnDelay, config_.return_delay_reg,
                                         now_us);
            if (sub_ == 2) return write_byte_config(xl320::kAddrStatusReturnLevel, 2, now_us);
            master_.set_return_delay_us(2u * config_.return_delay_reg);
            phase_ = Phase::kVerify;
            sub_ = 0;
            attempts_ = 0;
            return issue_boot(now_us);
        case Phase::kVerify:
            while (sub_ < n && !(config_mask_ & (1u << index[sub_]))) ++sub_;
            if (sub_ < n) return master_.read(ids[sub_], kVerifyAddr, kVerifyLen, now_us);
            phase_ = Phase::kProbe;
            sub_ = 0;
            attempts_ = 0;
            return issue_boot(now_us);
        case Phase::kProbe:
            if (n > 0 && sub_ == 0) return master_.sync_read(kStateAddr, kStateLen, ids, n, now_us);
            boot_.done = true;
            phase_ = Phase::kRun;
            next_cycle_us_ = now_us;
            return false;
        default:
            return false;
    }
}

void ServoManager::finish_boot_txn(uint64_t now_us) {
    const TxnResult r = master_.result();
    uint8_t ids[kMaxServos];
    uint8_t index[kMaxServos];
    const uint8_t n = present_ids(ids, index);
    switch (phase_) {
        case Phase::kReboot:
            ++sub_;
            next_cycle_us_ = now_us + kRebootWaitUs;
            break;
        case Phase::kPing: {
            BootServo& s = boot_.servo[sub_];
            if (r == TxnResult::kOk && master_.reply(0).len == 3) {
                const Reply& rep = master_.reply(0);
                s.answered = true;
                s.model = u16(rep.data);
                s.firmware = rep.data[2];
                if (s.model != xl320::kModelNumber) raise(sub_, kFaultWrongModel);
                note_error(sub_, rep.error);
            }
            ++sub_;  // a missing servo is pinged again in the next round
            break;
        }
        case Phase::kInspect: {
            const uint8_t servo = index[sub_];
            const Reply& rep = master_.reply(0);
            if (inspect_ping_) {
                finish_inspect_ping(servo, r == TxnResult::kOk && rep.len == 3, now_us);
            } else if (r == TxnResult::kOk && rep.len == kVerifyLen) {
                take_settings(servo, rep);
                BootServo& s = boot_.servo[servo];
                s.torque_on = rep.data[xl320::kAddrTorqueEnable - kVerifyAddr] != 0;
                if (s.return_delay_reg != config_.return_delay_reg || s.status_return_level != 2)
                    config_mask_ = static_cast<uint8_t>(config_mask_ | (1u << servo));
                ++sub_;
                attempts_ = 0;
                silent_rounds_ = 0;
                retry_delay_us_ = 0;
                inspect_unheard_ = false;
            } else if (boot_read_exhausted()) {
                inspect_ping_ = true;  // silent to reads: is it still there?
            }
            break;
        }
        case Phase::kConfigure:
            ++sub_;
            break;
        case Phase::kVerify: {
            const uint8_t servo = index[sub_];
            const Reply& rep = master_.reply(0);
            if (r == TxnResult::kOk && rep.len == kVerifyLen) {
                take_settings(servo, rep);
                BootServo& s = boot_.servo[servo];
                s.configured = true;
                s.torque_on = rep.data[xl320::kAddrTorqueEnable - kVerifyAddr] != 0;
                if (s.return_delay_reg != config_.return_delay_reg ||
                    s.status_return_level != 2 || s.torque_on)
                    raise(servo, kFaultConfig);
                ++sub_;
                attempts_ = 0;
            } else if (boot_read_exhausted()) {
                raise(servo, kFaultConfig);
                ++sub_;
            }
            break;
        }
        case Phase::kProbe:
            if (r == TxnResult::kOk) {
                boot_.sync_read = true;
                for (uint8_t k = 0; k < n; ++k) take_state(index[k], master_.reply(k));
                measured_.t_us = master_.tx_done_us();
                measured_.seq++;
                ++sub_;
            } else if (boot_read_exhausted()) {
                boot_.sync_read = false;  // per-servo reads from now on
                ++sub_;
            }
            break;
        default:
            break;
    }
}

// ---------------------------------------------------------------- run

GoalResult ServoManager::set_goals(const float* joint_rad, uint8_t count) {
    if (count != config_.count) return GoalResult::kBadCount;
    uint16_t ticks[kMaxServos];
    for (uint8_t i = 0; i < count; ++i) {
        const ConvertResult c = joint_to_tick(config_.joint[i], joint_rad[i], ticks[i]);
        if (c == ConvertResult::kNotFinite) return GoalResult::kNotFinite;
        if (c == ConvertResult::kOutOfLimits) return GoalResult::kOutOfLimits;
    }
    if (phase_ != Phase::kRun) return GoalResult::kNotReady;
    if (motion_blocked()) return GoalResult::kFaulted;
    if (!torque_on_ || torque_pending_) return GoalResult::kTorqueOff;
    for (uint8_t i = 0; i < count; ++i) goal_tick_[i] = ticks[i];
    goals_dirty_ = true;
    return GoalResult::kOk;
}

bool ServoManager::set_torque(bool on) {
    if (on && (phase_ != Phase::kRun || motion_blocked())) return false;
    torque_request_ = on;
    torque_pending_ = true;
    if (!on) goals_dirty_ = false;
    return true;
}

void ServoManager::set_led(uint8_t colour_bits) {
    led_ = static_cast<uint8_t>(colour_bits & 7u);
    led_pending_ = true;
}

void ServoManager::start_cycle(uint64_t now_us) {
    if (now_us >= next_cycle_us_ + config_.cycle_period_us) {
        stats_.overruns++;
        next_cycle_us_ = now_us;  // skip the lost slots instead of bursting
    }
    next_cycle_us_ += config_.cycle_period_us;
    cycle_start_us_ = now_us;
    step_ = Step::kTorque;
    sub_ = 0;
}

bool ServoManager::hold_present(uint64_t now_us) {
    uint8_t ids[kMaxServos];
    uint8_t index[kMaxServos];
    const uint8_t n = present_ids(ids, index);
    // Only servos with a valid measurement: a silent one cannot be told where it is.
    uint8_t hold_ids[kMaxServos];
    uint8_t data[2 * kMaxServos];
    uint8_t m_count = 0;
    for (uint8_t k = 0; k < n; ++k) {
        const JointMeasurement& m = measured_.joint[index[k]];
        if (!m.valid) continue;
        goal_tick_[index[k]] = m.tick;
        hold_ids[m_count] = ids[k];
        data[2 * m_count] = static_cast<uint8_t>(m.tick & 0xFFu);
        data[2 * m_count + 1] = static_cast<uint8_t>(m.tick >> 8);
        ++m_count;
    }
    return m_count > 0 &&
           master_.sync_write(xl320::kAddrGoalPosition, 2, hold_ids, data, m_count, now_us);
}

bool ServoManager::issue_cycle(uint64_t now_us) {
    uint8_t ids[kMaxServos];
    uint8_t index[kMaxServos];
    const uint8_t n = present_ids(ids, index);
    // Walk the steps until one starts a transaction; every step advances, so this ends.
    for (int guard = 0; guard < 16; ++guard) {
        switch (step_) {
            case Step::kTorque:
                if (torque_pending_ && n > 0) {
                    if (!torque_request_)
                        return write_byte_all(xl320::kAddrTorqueEnable, 0, now_us);
                    if (sub_ == 0) {
                        // Hold where the arm is before the motors take over (every servo's
                        // position must be known, or one of them would jump).
                        bool all_valid = true;
                        for (uint8_t k = 0; k < n; ++k)
                            all_valid = all_valid && measured_.joint[index[k]].valid;
                        if (all_valid && hold_present(now_us)) return true;
                        step_ = Step::kLed;  // no valid measurement yet: try next cycle
                        break;
                    }
                    return write_byte_all(xl320::kAddrTorqueEnable, 1, now_us);
                }
                step_ = Step::kLed;
                sub_ = 0;
                break;
            case Step::kLed:
                if (led_pending_ && n > 0) return write_byte_all(xl320::kAddrLed, led_, now_us);
                step_ = Step::kReaction;
                break;
            case Step::kReaction:
                if (reaction_pending_) {
                    reaction_pending_ = false;
                    if (config_.fault_action == FaultAction::kTorqueOff || !torque_on_) {
                        torque_on_ = false;
                        torque_pending_ = false;
                        if (write_byte_all(xl320::kAddrTorqueEnable, 0, now_us)) return true;
                    } else if (hold_present(now_us)) {
                        return true;
                    }
                }
                step_ = Step::kGoals;
                break;
            case Step::kGoals:
                if (goals_dirty_ && torque_on_ && !motion_blocked() && n > 0) {
                    uint8_t data[2 * kMaxServos];
                    for (uint8_t k = 0; k < n; ++k) {
                        const uint16_t t = goal_tick_[index[k]];
                        data[2 * k] = static_cast<uint8_t>(t & 0xFFu);
                        data[2 * k + 1] = static_cast<uint8_t>(t >> 8);
                    }
                    goals_dirty_ = false;
                    stats_.goal_writes++;
                    return master_.sync_write(xl320::kAddrGoalPosition, 2, ids, data, n, now_us);
                }
                step_ = Step::kRead;
                sub_ = 0;
                break;
            case Step::kRead:
                if (n > 0 && boot_.sync_read && sub_ == 0)
                    return master_.sync_read(kStateAddr, kStateLen, ids, n, now_us);
                if (n > 0 && !boot_.sync_read && sub_ < n)
                    return master_.read(ids[sub_], kStateAddr, kStateLen, now_us);
                step_ = Step::kHwError;
                sub_ = 0;
                break;
            case Step::kHwError:
                while (sub_ < n && !alert_[index[sub_]]) ++sub_;
                if (sub_ < n) return master_.read(ids[sub_], xl320::kAddrHardwareError, 1, now_us);
                step_ = Step::kDone;
                break;
            case Step::kDone:
            case Step::kNone:
                return false;
        }
    }
    return false;
}

void ServoManager::finish_cycle_txn(uint64_t now_us) {
    (void)now_us;
    uint8_t ids[kMaxServos];
    uint8_t index[kMaxServos];
    const uint8_t n = present_ids(ids, index);
    const TxnResult r = master_.result();
    switch (step_) {
        case Step::kTorque:
            if (torque_request_ && sub_ == 0) {
                sub_ = 1;
            } else {
                torque_on_ = torque_request_;
                torque_pending_ = false;
                step_ = Step::kLed;
                sub_ = 0;
            }
            break;
        case Step::kLed:
            led_pending_ = false;
            step_ = Step::kReaction;
            break;
        case Step::kReaction:
            step_ = Step::kGoals;
            break;
        case Step::kGoals:
            step_ = Step::kRead;
            sub_ = 0;
            break;
        case Step::kRead:
            if (boot_.sync_read) {
                for (uint8_t k = 0; k < n; ++k) {
                    const Reply& rep = master_.reply(k);
                    if (rep.received) {
                        take_state(index[k], rep);
                    } else {
                        note_missing(index[k]);
                    }
                }
                step_ = Step::kHwError;
                sub_ = 0;
            } else {
                const Reply& rep = master_.reply(0);
                if (r == TxnResult::kOk) {
                    take_state(index[sub_], rep);
                } else {
                    note_missing(index[sub_]);
                }
                if (++sub_ >= n) {
                    step_ = Step::kHwError;
                    sub_ = 0;
                }
            }
            measured_.t_us = master_.tx_done_us();
            measured_.seq++;
            break;
        case Step::kHwError: {
            const uint8_t servo = index[sub_];
            const Reply& rep = master_.reply(0);
            if (r == TxnResult::kOk && rep.len == 1) {
                const uint8_t hw = rep.data[0];
                measured_.joint[servo].hardware_error = hw;
                if (hw & xl320::kHwOverload) raise(servo, kFaultOverload);
                if (hw & xl320::kHwOverheating) raise(servo, kFaultOverheat);
                if (hw & xl320::kHwInputVoltage) raise(servo, kFaultVoltage);
                alert_[servo] = false;
            }
            ++sub_;
            break;
        }
        default:
            break;
    }
}

void ServoManager::take_state(size_t servo, const Reply& r) {
    note_error(servo, r.error);
    if (r.len != kStateLen || (r.error & kErrNumberMask)) {
        note_missing(servo);
        return;
    }
    misses_[servo] = 0;
    const JointConfig& j = config_.joint[servo];
    JointMeasurement& m = measured_.joint[servo];
    m.tick = u16(r.data);
    const uint16_t speed = u16(r.data + 2);
    const uint16_t load = u16(r.data + 4);
    m.angle_rad = tick_to_joint_rad(j, m.tick);
    m.rate_rad_s = speed_raw_to_joint_rad_s(j, speed);
    m.load = load_raw_to_fraction(load);
    m.load_units = load_raw_to_units(load);
    m.torque_nm = load_raw_to_joint_torque_nm(j, load);
    m.t_us = master_.tx_done_us();
    m.valid = true;
}

void ServoManager::note_missing(size_t servo) {
    stats_.missed_replies++;
    if (misses_[servo] < 255) misses_[servo]++;
    if (misses_[servo] >= config_.fault_after_misses) {
        raise(servo, kFaultNoReply);
        measured_.joint[servo].valid = false;
    }
}

void ServoManager::note_error(size_t servo, uint8_t error) {
    if (error & kErrAlert) alert_[servo] = true;
    if (error & kErrNumberMask) faults_ |= servo_fault(servo, kFaultStatus);
}

void ServoManager::poll(uint64_t now_us) {
    if (phase_ == Phase::kOff) return;
    // A transaction left over from before a restart runs out first; its result is stale.
    if (!waiting_ && master_.busy()) {
        if (!master_.poll(now_us)) return;
    }
    // A few transactions per call at most: a poll never runs long.
    for (int round = 0; round < 4; ++round) {
        if (waiting_) {
            if (!master_.poll(now_us)) return;
            waiting_ = false;
            if (phase_ == Phase::kRun) {
                finish_cycle_txn(now_us);
            } else {
                finish_boot_txn(now_us);
            }
        }
        if (phase_ != Phase::kRun) {
            if (!issue_boot(now_us)) return;
            waiting_ = true;
            continue;
        }
        if (step_ == Step::kDone || step_ == Step::kNone) {
            if (step_ == Step::kDone) {
                const uint32_t took = static_cast<uint32_t>(now_us - cycle_start_us_);
                stats_.last_cycle_us = took;
                if (took > stats_.worst_cycle_us) stats_.worst_cycle_us = took;
                stats_.cycles++;
                step_ = Step::kNone;
            }
            if (now_us < next_cycle_us_) return;
            start_cycle(now_us);
        }
        if (!issue_cycle(now_us)) continue;
        waiting_ = true;
    }
}

}  // namespace uavarm::dxl
