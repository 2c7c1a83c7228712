//! The process CPU time the bench report's cost columns read (its own test binary: CPU time
//! is the whole process's, so no other test may run beside it).

use std::time::{Duration, Instant};

use tpmddn_orchestrator::cpu::process_cpu_s;

#[test]
fn cpu_time_counts_work_and_not_sleep() {
    let Some(before) = process_cpu_s() else {
        eprintln!("SKIPPED: this platform reports no process CPU time");
        return;
    };
    // Spin until 0.2 s of CPU time is counted: on a core of its own that is 0.2 s of wall
    // time; on a loaded machine longer, so the spin gives up only after 30 s of wall time.
    let started = Instant::now();
    let mut x = 0u64;
    let mut busy = 0.0;
    while busy < 0.2 && started.elapsed() < Duration::from_secs(30) {
        for _ in 0..100_000 {
            x = std::hint::black_box(x.wrapping_mul(6364136223846793005).wrapping_add(1));
        }
        busy = process_cpu_s().unwrap() - before;
    }
    assert!(busy >= 0.2, "{busy} s of CPU while spinning for 30 s");
    let before = process_cpu_s().unwrap();
    std::thread::sleep(Duration::from_millis(300));
    let slept = process_cpu_s().unwrap() - before;
    assert!(slept < 0.1, "{slept} s of CPU while sleeping for 0.3 s");
}
