//! Real-time scheduling for a rig loop: a SCHED_FIFO priority, memory
//! locked against paging, and the loop pinned to one CPU (Linux).
//!
//! A 20 Hz loop on a busy Raspberry Pi is late now and then: another
//! process takes the CPU, a page of the loop's memory is swapped out, the
//! scheduler moves the thread. [`RealtimeOptions::apply`] asks the kernel
//! for each of the three on request, for the calling thread (the rig loop
//! runs on the thread that calls it), and says what it got. Each needs a
//! privilege: `CAP_SYS_NICE` (or an `rtprio` limit in
//! `/etc/security/limits.conf`) for the priority, `CAP_IPC_LOCK` (or a
//! large enough `memlock` limit) to lock the memory; without it the step
//! fails with one line saying which and how to grant it, before any valve
//! moves. Late ticks are still counted and logged by the loop's clock
//! ([`crate::pacing`]).

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// The highest SCHED_FIFO priority Linux allows.
pub const MAX_FIFO_PRIORITY: i32 = 99;

/// What to ask of the kernel for the rig loop's thread.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RealtimeOptions {
    /// SCHED_FIFO at this priority (1 … 99); `None` keeps the normal scheduler.
    pub fifo_priority: Option<i32>,
    /// Lock all of the process's memory, now and future (`mlockall`).
    pub lock_memory: bool,
    /// Run the loop's thread on this CPU only.
    pub cpu: Option<usize>,
}

impl RealtimeOptions {
    /// The options `--realtime` gives: SCHED_FIFO at priority 80 (above
    /// the kernel's threaded interrupts at 50), memory locked, no pinning.
    pub fn standard() -> Self {
        Self {
            fifo_priority: Some(80),
            lock_memory: true,
            cpu: None,
        }
    }

    /// Whether anything is asked.
    pub fn is_requested(&self) -> bool {
        self.fifo_priority.is_some() || self.lock_memory || self.cpu.is_some()
    }

    /// Why these options are refused before anything is asked of the kernel.
    ///
    /// # Errors
    /// [`Error::Options`] for a priority outside 1 … 99.
    pub fn check(&self) -> Result<()> {
        if let Some(p) = self.fifo_priority {
            if !(1..=MAX_FIFO_PRIORITY).contains(&p) {
                return Err(Error::Options {
                    message: format!(
                        "`realtime_priority` = {p} is not allowed: give 1 … {MAX_FIFO_PRIORITY}"
                    ),
                });
            }
        }
        Ok(())
    }

    /// Asks the kernel for each setting, for the calling thread; returns
    /// what was set, one phrase each (for the run's log).
    ///
    /// # Errors
    /// [`Error::Options`] for bad options; [`Error::Realtime`] naming the
    /// setting the kernel refused and the privilege it needs (anything set
    /// before it stays set); on a system other than Linux, for any request.
    pub fn apply(&self) -> Result<Vec<String>> {
        self.check()?;
        let mut done = Vec::new();
        if !self.is_requested() {
            return Ok(done);
        }
        if let Some(cpu) = self.cpu {
            os::pin_to_cpu(cpu)?;
            done.push(format!("pinned to CPU {cpu}"));
        }
        if self.lock_memory {
            os::lock_memory()?;
            done.push("memory locked".to_string());
        }
        if let Some(priority) = self.fifo_priority {
            os::fifo(priority)?;
            done.push(format!("SCHED_FIFO priority {priority}"));
        }
        Ok(done)
    }
}

#[cfg(target_os = "linux")]
mod os {
    use super::{Error, Result};

    fn refused(what: &str, how: &str) -> Error {
        Error::Realtime {
            message: format!("cannot {what}: {} ({how})", std::io::Error::last_os_error()),
        }
    }

    pub(super) fn pin_to_cpu(cpu: usize) -> Result<()> {
        // SAFETY: `set` is a plain bit set the macros fill; the call reads
        // `size_of::<cpu_set_t>()` bytes of it, all initialised.
        let set = unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            if cpu >= libc::CPU_SETSIZE as usize {
                return Err(Error::Options {
                    message: format!(
                        "`realtime_cpu` = {cpu} is not allowed: give a CPU below {}",
                        libc::CPU_SETSIZE
                    ),
                });
            }
            libc::CPU_SET(cpu, &mut set);
            set
        };
        // SAFETY: pid 0 is the calling thread; `set` lives across the call.
        let status =
            unsafe { libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) };
        if status != 0 {
            return Err(refused(
                &format!("pin the loop to CPU {cpu}"),
                "is it online and allowed to this process? see `nproc` and `taskset -p $$`",
            ));
        }
        Ok(())
    }

    pub(super) fn lock_memory() -> Result<()> {
        // SAFETY: mlockall takes flags only.
        let status = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
        if status != 0 {
            return Err(refused(
                "lock the memory (mlockall)",
                "needs CAP_IPC_LOCK or a `memlock unlimited` line in /etc/security/limits.conf",
            ));
        }
        Ok(())
    }

    pub(super) fn fifo(priority: i32) -> Result<()> {
        let param = libc::sched_param {
            sched_priority: priority,
        };
        // SAFETY: pid 0 is the calling thread; `param` lives across the call.
        let status = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
        if status != 0 {
            return Err(refused(
                &format!("run at SCHED_FIFO priority {priority}"),
                "needs root, CAP_SYS_NICE, or an `rtprio 99` line in /etc/security/limits.conf",
            ));
        }
        Ok(())
    }
}

#[cfg(not(target_os = "linux"))]
mod os {
    use super::{Error, Result};

    fn unsupported() -> Error {
        Error::Realtime {
            message: "real-time scheduling is built for Linux only".into(),
        }
    }

    pub(super) fn pin_to_cpu(_cpu: usize) -> Result<()> {
        Err(unsupported())
    }

    pub(super) fn lock_memory() -> Result<()> {
        Err(unsupported())
    }

    pub(super) fn fifo(_priority: i32) -> Result<()> {
        Err(unsupported())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_priority_outside_the_kernels_range_is_refused_before_asking() {
        for p in [0, -1, 100] {
            let options = RealtimeOptions {
                fifo_priority: Some(p),
                ..RealtimeOptions::default()
            };
            let err = options.apply().unwrap_err().to_string();
            assert!(
                err.contains("1 … 99") && err.contains(&p.to_string()),
                "{err}"
            );
        }
        assert!(RealtimeOptions::default().apply().unwrap().is_empty());
        assert!(RealtimeOptions::standard().is_requested());
    }

    #[cfg(target_os = "linux")]
    #[test]
    fn pinning_to_an_allowed_cpu_works_and_a_missing_one_is_one_line() {
        // Pin a thread of its own, so the test runner's threads stay free.
        std::thread::spawn(|| {
            let options = RealtimeOptions {
                cpu: Some(0),
                ..RealtimeOptions::default()
            };
            assert_eq!(
                options.apply().unwrap(),
                vec!["pinned to CPU 0".to_string()]
            );
            let absent = RealtimeOptions {
                cpu: Some(1000),
                ..RealtimeOptions::default()
            };
            let err = absent.apply().unwrap_err().to_string();
            assert!(err.contains("CPU 1000") && !err.contains('\n'), "{err}");
        })
        .join()
        .unwrap();
    }

    #[cfg(target_os = "linux")]
    #[test]
    fn fifo_either_works_or_says_what_privilege_it_needs() {
        std::thread::spawn(|| {
            let options = RealtimeOptions {
                fifo_priority: Some(1),
                ..RealtimeOptions::default()
            };
            match options.apply() {
                // Running with the privilege (root in a container): it took.
                Ok(done) => {
                    assert_eq!(done, vec!["SCHED_FIFO priority 1".to_string()]);
                    // SAFETY: a query of the calling thread's policy.
                    assert_eq!(unsafe { libc::sched_getscheduler(0) }, libc::SCHED_FIFO);
                }
                Err(e) => {
                    let text = e.to_string();
                    assert!(
                        text.contains("CAP_SYS_NICE") && text.contains("priority 1"),
                        "{text}"
                    );
                }
            }
        })
        .join()
        .unwrap();
    }
}
