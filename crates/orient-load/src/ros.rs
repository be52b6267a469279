//! ROS 2 bags in `orient-load replay`: which Imu topic a
//! `sensor_msgs/msg/MagneticField` topic joins, and how one stream's Imu and
//! magnetometer messages become samples.
//!
//! A stream per Imu topic. A MagneticField topic joins the one Imu topic of
//! its namespace (`/imu/mag` → `/imu/data`), or, when there is none there,
//! the file's only Imu topic; a MagneticField topic with no such Imu topic
//! (none, or several to choose from) is reported and not replayed.
//!
//! Samples are the Imu messages (gyro from `angular_velocity`, acc from
//! `linear_acceleration`); a magnetometer reading (tesla, sent as it is: the
//! contract takes any unit) rides on the first Imu sample stamped at or
//! after it that is not sent yet. When several readings would ride on one
//! sample, the newest is kept and the others are counted as dropped. A stamp
//! not after the previous one of the same topic is skipped.

use orient_wire::json::SampleJson;
use std::collections::HashMap;

/// The ROS 2 IMU message.
pub const IMU: &str = "sensor_msgs/msg/Imu";
/// The ROS 2 magnetometer message.
pub const MAG: &str = "sensor_msgs/msg/MagneticField";

/// The part of a topic before its last `/` (`""` for `/imu` and `imu`).
fn namespace(topic: &str) -> &str {
    topic.rsplit_once('/').map_or("", |(ns, _)| ns)
}

/// The Imu topic each MagneticField topic joins (see the module docs), and
/// a note for each one that joins none.
#[must_use]
pub fn pair_mag_topics(imu: &[&str], mag: &[&str]) -> (HashMap<String, String>, Vec<String>) {
    let mut pairs = HashMap::new();
    let mut notes = Vec::new();
    for m in mag {
        let near: Vec<&str> = imu
            .iter()
            .copied()
            .filter(|i| namespace(i) == namespace(m))
            .collect();
        let chosen = match (near.as_slice(), imu) {
            ([one], _) | ([], [one]) => Some(*one),
            _ => None,
        };
        match chosen {
            Some(i) => {
                pairs.insert((*m).to_string(), i.to_string());
            }
            None => notes.push(format!(
                "{MAG} topic {m} is not replayed: {} Imu topics in its namespace and {} in the file \
                 (it joins the one of its namespace, or the file's only one)",
                near.len(),
                imu.len()
            )),
        }
    }
    (pairs, notes)
}

/// Why a message was skipped (the note to report).
pub type Skip = String;

/// One stream's samples on their way to the daemon.
#[derive(Debug, Default)]
pub struct Merge {
    last_imu: Option<u64>,
    last_mag: Option<u64>,
    /// Imu samples not sent yet, by time.
    pending: Vec<SampleJson>,
    /// A magnetometer reading newer than every pending sample.
    waiting: Option<(u64, [f64; 3])>,
    /// Magnetometer readings sent (on a sample).
    pub mag_sent: u64,
    /// Magnetometer readings dropped: a newer one rode on the same sample, or
    /// no Imu sample came after it.
    pub mag_dropped: u64,
}

/// Refuses a stamp not after `last`.
fn after(kind: &str, t_ns: u64, last: Option<u64>) -> Result<(), Skip> {
    match last {
        Some(last) if t_ns <= last => {
            let what = if t_ns == last { "repeats" } else { "is before" };
            Err(format!(
                "{kind} stamp {t_ns} ns {what} the previous one ({last} ns): skipped"
            ))
        }
        _ => Ok(()),
    }
}

impl Merge {
    /// Takes an Imu message's sample.
    pub fn imu(&mut self, t_ns: u64, gyro: [f64; 3], acc: [f64; 3]) -> Result<(), Skip> {
        after("Imu", t_ns, self.last_imu)?;
        self.last_imu = Some(t_ns);
        let mag = match self.waiting {
            Some((t, m)) if t <= t_ns => {
                self.waiting = None;
                Some(m)
            }
            _ => None,
        };
        self.pending.push(SampleJson {
            t_ns,
            gyro,
            acc: Some(acc),
            mag,
        });
        Ok(())
    }

    /// Takes a magnetometer reading.
    pub fn mag(&mut self, t_ns: u64, mag: [f64; 3]) -> Result<(), Skip> {
        after("MagneticField", t_ns, self.last_mag)?;
        self.last_mag = Some(t_ns);
        match self.pending.iter_mut().find(|s| s.t_ns >= t_ns) {
            Some(s) => {
                if s.mag.replace(mag).is_some() {
                    self.mag_dropped += 1;
                }
            }
            None => {
                if self.waiting.replace((t_ns, mag)).is_some() {
                    self.mag_dropped += 1;
                }
            }
        }
        Ok(())
    }

    /// The oldest `batch` samples, once more than `batch` wait (the newest
    /// stays for a reading stamped like it that comes after it in the file).
    pub fn full_batch(&mut self, batch: usize) -> Option<Vec<SampleJson>> {
        (self.pending.len() > batch).then(|| self.take(batch))
    }

    /// Every waiting sample (at the end of the file); a reading still
    /// waiting for a sample is dropped.
    pub fn rest(&mut self) -> Vec<SampleJson> {
        if self.waiting.take().is_some() {
            self.mag_dropped += 1;
        }
        self.take(self.pending.len())
    }

    fn take(&mut self, n: usize) -> Vec<SampleJson> {
        let out: Vec<SampleJson> = self.pending.drain(..n).collect();
        self.mag_sent += out.iter().filter(|s| s.mag.is_some()).count() as u64;
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_mag_topic_joins_the_imu_topic_of_its_namespace_or_the_only_one() {
        let (p, notes) = pair_mag_topics(
            &["/imu/data", "/arm/imu"],
            &["/imu/mag", "/arm/mag", "/mag"],
        );
        assert_eq!(p["/imu/mag"], "/imu/data");
        assert_eq!(p["/arm/mag"], "/arm/imu");
        assert!(!p.contains_key("/mag"));
        assert_eq!(notes.len(), 1);
        assert!(notes[0].contains("/mag is not replayed"), "{notes:?}");
        let (p, notes) = pair_mag_topics(&["/imu/data"], &["/magnetometer"]);
        assert_eq!(p["/magnetometer"], "/imu/data");
        assert!(notes.is_empty());
        let (p, notes) = pair_mag_topics(&["/a/imu", "/a/imu2"], &["/a/mag"]);
        assert!(p.is_empty());
        assert!(
            notes[0].contains("2 Imu topics in its namespace"),
            "{notes:?}"
        );
        let (p, _) = pair_mag_topics(&[], &["/a/mag"]);
        assert!(p.is_empty());
    }

    fn mags(v: &[SampleJson]) -> Vec<(u64, Option<f64>)> {
        v.iter().map(|s| (s.t_ns, s.mag.map(|m| m[0]))).collect()
    }

    #[test]
    fn a_reading_rides_on_the_first_unsent_sample_at_or_after_it() {
        let mut m = Merge::default();
        let g = [0.0; 3];
        m.imu(10, g, g).unwrap();
        m.mag(10, [1.0; 3]).unwrap(); // same stamp, after it in the file
        m.mag(15, [2.0; 3]).unwrap(); // waits for the next sample
        m.imu(20, g, g).unwrap();
        m.imu(30, g, g).unwrap();
        m.mag(25, [3.0; 3]).unwrap(); // late in the file: rides on 30
        m.mag(28, [4.0; 3]).unwrap(); // also on 30: 3.0 is dropped
        assert!(m.full_batch(3).is_none(), "3 samples wait, not more");
        m.imu(40, g, g).unwrap();
        let b = m.full_batch(3).expect("a batch");
        assert_eq!(
            mags(&b),
            [(10, Some(1.0)), (20, Some(2.0)), (30, Some(4.0))]
        );
        m.mag(50, [5.0; 3]).unwrap(); // no sample after it
        assert_eq!(mags(&m.rest()), [(40, None)]);
        assert_eq!((m.mag_sent, m.mag_dropped), (3, 2));
    }

    #[test]
    fn repeated_and_earlier_stamps_are_skipped_per_topic() {
        let mut m = Merge::default();
        let g = [0.0; 3];
        m.imu(10, g, g).unwrap();
        assert!(m.imu(10, g, g).unwrap_err().contains("repeats"));
        assert!(m.imu(5, g, g).unwrap_err().contains("is before"));
        m.mag(3, g).unwrap();
        assert!(
            m.mag(3, g)
                .unwrap_err()
                .contains("MagneticField stamp 3 ns repeats")
        );
        assert_eq!(m.rest().len(), 1);
    }
}
