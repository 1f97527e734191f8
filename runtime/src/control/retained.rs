//! The `learner` controller with its weights retained on disk while it learns in the scan
//! (the IEC 61131 "retain" idea).
//!
//! # How the scan stays clean
//! File I/O has no place in a scan. At every `every`-th episode end (plant time, inside the
//! scan) the learner's snapshot is copied into a buffer allocated up front, under a mutex the
//! scan only ever `try_lock`s, and a writer thread is woken; the writer copies the buffer out
//! and writes the file with [`crate::retain::save`] (temp file, fsync, rename, fsync of the
//! directory). If the writer still holds the buffer, the scan skips that save (counted) and
//! tries again at the next episode end; a snapshot the writer has not taken yet when the
//! next one arrives is replaced by it (counted the same way). So in the scan: no allocation,
//! no I/O, no blocking (a snapshot of the paper's learner is 18.6 kB, copied in a few µs).
//!
//! [`RetainedLearner::finish`] stops the writer and writes the final state synchronously,
//! between scans, at shutdown.
//!
//! # Loading
//! [`RetainedLearner::open`] loads the file when it exists: a file of another learner, of
//! another length or with a bad checksum is refused with the file's name and nothing is
//! loaded ([`crate::retain::RetainError`]); a missing file means learning from scratch.

use std::path::{Path, PathBuf};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;

use super::learned::{Learned, LearnedError};
use super::{Action, Controller, PeriodOutcome, ProcessInputs};
use crate::episode::EpisodeRecord;
use crate::retain::{self, RetainError, Retained};

/// Why a retained learner could not be opened or finished.
#[derive(Debug, thiserror::Error)]
pub enum RetainedError {
    /// The retain file could not be read, written, or is not this learner's.
    #[error(transparent)]
    Retain(#[from] RetainError),
    /// The learner refused the retained snapshot.
    #[error("{file}: refusing the retained learner: {source}")]
    Restore {
        /// The file.
        file: PathBuf,
        /// What the learner refused.
        source: LearnedError,
    },
    /// The writer thread could not be started.
    #[error("cannot start the retain writer thread: {0}")]
    Thread(std::io::Error),
}

/// What a retained learner did, reported at [`RetainedLearner::finish`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RetainCounts {
    /// Episodes learned in total (those loaded plus this run's).
    pub episodes: u64,
    /// Files written by the writer thread during the run.
    pub background_saves: u64,
    /// Episode-end snapshots not written: the writer still held the buffer, or a newer
    /// snapshot replaced one it had not taken yet.
    pub skipped: u64,
}

#[derive(Debug)]
struct Slot {
    buf: Vec<u8>,
    episodes: u64,
    fresh: bool,
    stop: bool,
    saves: u64,
    error: Option<RetainError>,
}

#[derive(Debug)]
struct Shared {
    slot: Mutex<Slot>,
    wake: Condvar,
}

/// The `learner` controller persisting its weights (see the module header).
#[derive(Debug)]
pub struct RetainedLearner {
    learned: Learned,
    path: PathBuf,
    kind: u32,
    every: u64,
    episodes: u64,
    since_save: u64,
    skipped: u64,
    shared: Arc<Shared>,
    writer: Option<JoinHandle<()>>,
}

impl RetainedLearner {
    /// Wrap `learned`, first restoring it from `path` if the file exists; saves every
    /// `every` episodes (at least 1). Returns the episodes loaded (`None`: no file).
    ///
    /// # Errors
    /// [`RetainedError`] naming the file; nothing is loaded then.
    pub fn open(
        mut learned: Learned,
        path: &Path,
        every: u32,
    ) -> Result<(Self, Option<u64>), RetainedError> {
        let kind = learned.retain_kind();
        let len = learned.snapshot_len();
        let loaded = match retain::load_expecting(path, kind, len)? {
            Some(r) => {
                learned
                    .restore(&r.payload)
                    .map_err(|source| RetainedError::Restore {
                        file: path.to_owned(),
                        source,
                    })?;
                Some(r.episodes)
            }
            None => None,
        };
        let shared = Arc::new(Shared {
            slot: Mutex::new(Slot {
                buf: vec![0; len],
                episodes: 0,
                fresh: false,
                stop: false,
                saves: 0,
                error: None,
            }),
            wake: Condvar::new(),
        });
        let writer = {
            let shared = Arc::clone(&shared);
            let path = path.to_owned();
            std::thread::Builder::new()
                .name("ecoscan-retain".into())
                .spawn(move || write_loop(&shared, &path, kind, len))
                .map_err(RetainedError::Thread)?
        };
        Ok((
            RetainedLearner {
                learned,
                path: path.to_owned(),
                kind,
                every: u64::from(every.max(1)),
                episodes: loaded.unwrap_or(0),
                since_save: 0,
                skipped: 0,
                shared,
                writer: Some(writer),
            },
            loaded,
        ))
    }

    /// The learner.
    pub fn learned(&self) -> &Learned {
        &self.learned
    }

    /// Stop the writer thread and write the current state (between scans, at shutdown).
    ///
    /// # Errors
    /// The first error of a background save, or of the final save.
    pub fn finish(&mut self) -> Result<RetainCounts, RetainError> {
        if let Ok(mut s) = self.shared.slot.lock() {
            s.stop = true;
        }
        self.shared.wake.notify_one();
        if let Some(w) = self.writer.take() {
            let _ = w.join();
        }
        let (saves, error) = match self.shared.slot.lock() {
            Ok(mut s) => (s.saves, s.error.take()),
            Err(_) => (0, None),
        };
        if let Some(e) = error {
            return Err(e);
        }
        retain::save(
            &self.path,
            &Retained {
                kind: self.kind,
                episodes: self.episodes,
                payload: self.learned.export(),
            },
        )?;
        Ok(RetainCounts {
            episodes: self.episodes,
            background_saves: saves,
            skipped: self.skipped,
        })
    }

    /// In the scan: hand the snapshot to the writer if it is free.
    fn offer_snapshot(&mut self) {
        let Ok(mut s) = self.shared.slot.try_lock() else {
            self.skipped += 1;
            return;
        };
        let replaced = s.fresh;
        if self.learned.export_into(&mut s.buf) {
            // A snapshot the writer had not taken yet is superseded by this one.
            self.skipped += u64::from(replaced);
            s.episodes = self.episodes;
            s.fresh = true;
            self.since_save = 0;
            drop(s);
            self.shared.wake.notify_one();
        }
    }
}

impl Drop for RetainedLearner {
    fn drop(&mut self) {
        // Without `finish` (e.g. on an error path) the writer still stops; the state since
        // the last background save is not written.
        if let Ok(mut s) = self.shared.slot.lock() {
            s.stop = true;
        }
        self.shared.wake.notify_one();
        if let Some(w) = self.writer.take() {
            let _ = w.join();
        }
    }
}

fn write_loop(shared: &Shared, path: &Path, kind: u32, len: usize) {
    let mut payload = vec![0u8; len];
    loop {
        let episodes = {
            let Ok(mut s) = shared.slot.lock() else {
                return;
            };
            while !s.fresh && !s.stop {
                s = match shared.wake.wait(s) {
                    Ok(s) => s,
                    Err(_) => return,
                };
            }
            if !s.fresh {
                return;
            }
            payload.copy_from_slice(&s.buf);
            s.fresh = false;
            s.episodes
        };
        let result = retain::save(
            path,
            &Retained {
                kind,
                episodes,
                payload: payload.clone(),
            },
        );
        if let Ok(mut s) = shared.slot.lock() {
            match result {
                Ok(()) => s.saves += 1,
                Err(e) => {
                    if s.error.is_none() {
                        s.error = Some(e);
                    }
                }
            }
        }
    }
}

impl Controller for RetainedLearner {
    fn name(&self) -> &'static str {
        self.learned.name()
    }

    fn decide(
        &mut self,
        inputs: &ProcessInputs,
        now_s: f64,
        previous: Option<&PeriodOutcome>,
    ) -> Action {
        self.learned.decide(inputs, now_s, previous)
    }

    fn episode_end(&mut self, episode: &EpisodeRecord) {
        self.learned.episode_end(episode);
        self.episodes += 1;
        self.since_save += 1;
        if self.since_save >= self.every {
            self.offer_snapshot();
        }
    }

    fn exploration_sigma(&self) -> Option<f64> {
        self.learned.exploration_sigma()
    }
}
