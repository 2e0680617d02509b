// Fixed-rate cooperative scheduler over a declarative task table (ArduPilot's SCHED_TASK
// idea): one constexpr row per task says what it is called, how often it runs (a fixed
// period, or the parameter that sets its rate), when it first runs, the run time it is
// budgeted, which of the schema's Task slots its time is reported in, and the member
// function that does the work. Every loop pass runs the due rows in table order, each at
// most once, and measures each run (last and worst time, cycles) for STATUS and the budget.
#pragma once

#include <cstddef>
#include <cstdint>

#include "core/app/params.hpp"
#include "uavarm_protocol.hpp"

namespace uavarm::app {

struct TaskTiming {
    uint32_t runs = 0;
    uint32_t overruns = 0;     // times the task started later than one period after due
    uint32_t over_budget = 0;  // runs that took longer than the row's budget_us
    uint32_t last_us = 0;
    uint32_t worst_us = 0;
    // From the board's cycle counter (0 where it has none): for the CPU budget.
    uint64_t total_cycles = 0;
    uint32_t worst_cycles = 0;
};

template <class Owner>
struct TaskRow {
    using Run = void (Owner::*)(uint64_t now_us);
    using RateHz = uint16_t AppParams::*;

    const char* name;
    // The STATUS task_worst_us slot this row's run time counts into (several rows may share
    // one: the schema's Task list is coarser than the table).
    proto::Task report_as;
    // Without rate_hz: the period. With it: the period while the rate is non-zero, where 0
    // means one second / rate (the owner sets the periods from the parameters, see
    // App::set_rates()).
    uint32_t period_us;
    RateHz rate_hz;  // the AppParams field that sets the rate; nullptr for a fixed period
    // The first period after start, instead of the row's period (0: the period): spreads
    // the heavy tasks over different loop passes.
    uint32_t phase_us;
    // What one run may take at 72 MHz (from `make fwbudget` with margin); a run over it is
    // counted in TaskTiming::over_budget, nothing else changes.
    uint32_t budget_us;
    Run run;
};

template <class Owner, size_t N>
class Scheduler {
public:
    using Row = TaskRow<Owner>;

    // The table outlives the scheduler (a constexpr array). Every row starts without a
    // period and does not run until set_period() gives it one.
    explicit Scheduler(const Row (&table)[N]) : table_(table) {}

    void set_period(size_t i, uint32_t period_us) {
        if (i < N && period_us != 0) state_[i].period_us = period_us;
    }
    uint32_t period(size_t i) const { return state_[i].period_us; }
    // Makes row i due at now_us when it was due later (input woke the loop between two of
    // its runs); its next run after that is one period later.
    void make_due(size_t i, uint64_t now_us) {
        if (i < N && state_[i].period_us != 0 && state_[i].due_us > now_us)
            state_[i].due_us = now_us;
    }

    // Runs every row that is due at now_us (each at most once per call) on owner; now_fn
    // gives the time after each run for its duration, cycles_fn the cycle counter.
    template <typename NowFn, typename CyclesFn>
    void run_due(Owner& owner, uint64_t now_us, NowFn now_fn, CyclesFn cycles_fn);

    // Earliest time at which some row is due.
    uint64_t next_due_us() const {
        uint64_t next = UINT64_MAX;
        for (size_t i = 0; i < N; ++i)
            if (state_[i].period_us != 0 && state_[i].due_us < next) next = state_[i].due_us;
        return next;
    }

    static constexpr size_t count() { return N; }
    const Row& row(size_t i) const { return table_[i]; }
    const char* name(size_t i) const { return table_[i].name; }
    const TaskTiming& timing(size_t i) const { return state_[i].timing; }
    void reset_worst() {
        for (auto& s : state_) s.timing.worst_us = 0;
    }

private:
    struct State {
        uint32_t period_us = 0;
        uint64_t due_us = 0;
        TaskTiming timing;
    };
    const Row* table_;
    State state_[N];
};

template <class Owner, size_t N>
template <typename NowFn, typename CyclesFn>
void Scheduler<Owner, N>::run_due(Owner& owner, uint64_t now_us, NowFn now_fn,
                                  CyclesFn cycles_fn) {
    for (size_t i = 0; i < N; ++i) {
        const Row& row = table_[i];
        State& t = state_[i];
        if (t.period_us == 0 || now_us < t.due_us) continue;
        const uint32_t period =
            t.timing.runs == 0 && row.phase_us != 0 ? row.phase_us : t.period_us;
        if (now_us >= t.due_us + period) {
            t.timing.overruns++;
            t.due_us = now_us;  // skip missed slots rather than bursting to catch up
        }
        t.due_us += period;
        const uint64_t start = now_fn();
        const uint32_t c0 = cycles_fn();
        (owner.*row.run)(start);
        const uint32_t cycles = cycles_fn() - c0;
        const uint64_t end = now_fn();
        const uint32_t took = static_cast<uint32_t>(end - start);
        t.timing.total_cycles += cycles;
        if (cycles > t.timing.worst_cycles) t.timing.worst_cycles = cycles;
        t.timing.runs++;
        t.timing.last_us = took;
        if (took > t.timing.worst_us) t.timing.worst_us = took;
        if (took > row.budget_us) t.timing.over_budget++;
        now_us = end;
    }
}

}  // namespace uavarm::app
