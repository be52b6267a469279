//! A small reader of ROS 2 CDR messages (the `cdr` message encoding of ROS 2
//! bags in MCAP): `sensor_msgs/msg/Imu` and `sensor_msgs/msg/MagneticField`.
//!
//! CDR (OMG XCDR1 as ROS 2 writes it): a 4-byte encapsulation header (bytes
//! 0–1: `00 01` little-endian, `00 00` big-endian; bytes 2–3: options), then
//! the fields in declaration order, each primitive aligned to its own size
//! counted from the end of the header; a string is a `u32` length (including
//! its terminating NUL) and its bytes.

use thiserror::Error;

/// Why a message could not be read.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[non_exhaustive]
pub enum CdrError {
    /// The message ends before the field.
    #[error("message ends early ({len} bytes) reading {field}")]
    Truncated {
        /// Bytes in the message.
        len: usize,
        /// The field being read.
        field: &'static str,
    },
    /// The encapsulation header names an encoding this reader does not read.
    #[error("unsupported CDR encapsulation {0:#06x} (expected CDR_LE 0x0001 or CDR_BE 0x0000)")]
    Encapsulation(u16),
}

/// A ROS time stamp (`builtin_interfaces/msg/Time`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Stamp {
    /// Seconds (may be negative in principle).
    pub sec: i32,
    /// Nanoseconds within the second.
    pub nanosec: u32,
}

impl Stamp {
    /// Nanoseconds since the epoch, or `None` for a time before it.
    #[must_use]
    pub fn t_ns(&self) -> Option<u64> {
        let sec = u64::try_from(self.sec).ok()?;
        sec.checked_mul(1_000_000_000)?
            .checked_add(u64::from(self.nanosec))
    }
}

/// The fields of `sensor_msgs/msg/Imu` a gyro stream uses.
#[derive(Debug, Clone, PartialEq)]
pub struct Imu {
    /// `header.stamp`.
    pub stamp: Stamp,
    /// `header.frame_id`.
    pub frame_id: String,
    /// `angular_velocity`, rad/s.
    pub angular_velocity: [f64; 3],
    /// `linear_acceleration`, m/s².
    pub linear_acceleration: [f64; 3],
}

/// The fields of `sensor_msgs/msg/MagneticField`.
#[derive(Debug, Clone, PartialEq)]
pub struct MagneticField {
    /// `header.stamp`.
    pub stamp: Stamp,
    /// `magnetic_field`, tesla.
    pub magnetic_field: [f64; 3],
}

/// A cursor over one CDR message body.
struct Reader<'a> {
    buf: &'a [u8],
    /// Offset into `buf` (the body starts at 4, after the header).
    pos: usize,
    little: bool,
}

impl<'a> Reader<'a> {
    fn new(buf: &'a [u8]) -> Result<Self, CdrError> {
        if buf.len() < 4 {
            return Err(CdrError::Truncated {
                len: buf.len(),
                field: "encapsulation header",
            });
        }
        let little = match u16::from_be_bytes([buf[0], buf[1]]) {
            0x0001 => true,
            0x0000 => false,
            other => return Err(CdrError::Encapsulation(other)),
        };
        Ok(Self {
            buf,
            pos: 4,
            little,
        })
    }

    fn take<const N: usize>(&mut self, field: &'static str) -> Result<[u8; N], CdrError> {
        // Alignment counts from the end of the encapsulation header.
        let rel = self.pos - 4;
        self.pos += (N - rel % N) % N;
        let bytes = self
            .buf
            .get(self.pos..self.pos + N)
            .ok_or(CdrError::Truncated {
                len: self.buf.len(),
                field,
            })?;
        self.pos += N;
        let mut out = [0u8; N];
        out.copy_from_slice(bytes);
        if !self.little {
            out.reverse();
        }
        Ok(out)
    }

    fn u32(&mut self, field: &'static str) -> Result<u32, CdrError> {
        Ok(u32::from_le_bytes(self.take::<4>(field)?))
    }

    fn i32(&mut self, field: &'static str) -> Result<i32, CdrError> {
        Ok(i32::from_le_bytes(self.take::<4>(field)?))
    }

    fn f64(&mut self, field: &'static str) -> Result<f64, CdrError> {
        Ok(f64::from_le_bytes(self.take::<8>(field)?))
    }

    fn vec3(&mut self, field: &'static str) -> Result<[f64; 3], CdrError> {
        Ok([self.f64(field)?, self.f64(field)?, self.f64(field)?])
    }

    fn skip_f64s(&mut self, n: usize, field: &'static str) -> Result<(), CdrError> {
        for _ in 0..n {
            self.f64(field)?;
        }
        Ok(())
    }

    fn string(&mut self, field: &'static str) -> Result<String, CdrError> {
        let len = self.u32(field)? as usize;
        let bytes =
            self.buf
                .get(self.pos..self.pos.saturating_add(len))
                .ok_or(CdrError::Truncated {
                    len: self.buf.len(),
                    field,
                })?;
        self.pos += len;
        let text = bytes.strip_suffix(&[0]).unwrap_or(bytes);
        Ok(String::from_utf8_lossy(text).into_owned())
    }

    /// `std_msgs/msg/Header`: stamp and frame id.
    fn header(&mut self) -> Result<(Stamp, String), CdrError> {
        let sec = self.i32("header.stamp.sec")?;
        let nanosec = self.u32("header.stamp.nanosec")?;
        let frame_id = self.string("header.frame_id")?;
        Ok((Stamp { sec, nanosec }, frame_id))
    }
}

/// Reads a CDR-encoded `sensor_msgs/msg/Imu`.
pub fn imu(buf: &[u8]) -> Result<Imu, CdrError> {
    let mut r = Reader::new(buf)?;
    let (stamp, frame_id) = r.header()?;
    r.skip_f64s(4, "orientation")?;
    r.skip_f64s(9, "orientation_covariance")?;
    let angular_velocity = r.vec3("angular_velocity")?;
    r.skip_f64s(9, "angular_velocity_covariance")?;
    let linear_acceleration = r.vec3("linear_acceleration")?;
    r.skip_f64s(9, "linear_acceleration_covariance")?;
    Ok(Imu {
        stamp,
        frame_id,
        angular_velocity,
        linear_acceleration,
    })
}

/// Reads a CDR-encoded `sensor_msgs/msg/MagneticField`.
pub fn magnetic_field(buf: &[u8]) -> Result<MagneticField, CdrError> {
    let mut r = Reader::new(buf)?;
    let (stamp, _) = r.header()?;
    let magnetic_field = r.vec3("magnetic_field")?;
    r.skip_f64s(9, "magnetic_field_covariance")?;
    Ok(MagneticField {
        stamp,
        magnetic_field,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A CDR writer for the tests: the same layout rules, written
    /// independently of the reader's cursor.
    struct W {
        out: Vec<u8>,
        little: bool,
    }

    impl W {
        fn new(little: bool) -> Self {
            let out = if little {
                vec![0, 1, 0, 0]
            } else {
                vec![0, 0, 0, 0]
            };
            Self { out, little }
        }
        fn pad(&mut self, n: usize) {
            while (self.out.len() - 4) % n != 0 {
                self.out.push(0);
            }
        }
        fn u32(&mut self, v: u32) {
            self.pad(4);
            let b = if self.little {
                v.to_le_bytes()
            } else {
                v.to_be_bytes()
            };
            self.out.extend_from_slice(&b);
        }
        fn f64(&mut self, v: f64) {
            self.pad(8);
            let b = if self.little {
                v.to_le_bytes()
            } else {
                v.to_be_bytes()
            };
            self.out.extend_from_slice(&b);
        }
        fn string(&mut self, s: &str) {
            self.u32(s.len() as u32 + 1);
            self.out.extend_from_slice(s.as_bytes());
            self.out.push(0);
        }
        fn imu(mut self, sec: u32, ns: u32, frame: &str, w: [f64; 3], a: [f64; 3]) -> Vec<u8> {
            self.u32(sec);
            self.u32(ns);
            self.string(frame);
            for v in [0.0, 0.0, 0.0, 1.0] {
                self.f64(v);
            }
            for _ in 0..9 {
                self.f64(-1.0);
            }
            w.iter().for_each(|&v| self.f64(v));
            for _ in 0..9 {
                self.f64(0.5);
            }
            a.iter().for_each(|&v| self.f64(v));
            for _ in 0..9 {
                self.f64(0.25);
            }
            self.out
        }
    }

    #[test]
    fn reads_imu_in_both_byte_orders_and_any_frame_id_length() {
        for little in [true, false] {
            // Frame ids of every length modulo 8 move the doubles' padding.
            for frame in ["", "a", "imu", "imu_link", "base_imu_link_7"] {
                let buf = W::new(little).imu(12, 345, frame, [0.1, -0.2, 0.3], [1.0, 2.0, 9.81]);
                let m = imu(&buf).unwrap();
                assert_eq!(m.stamp.t_ns(), Some(12_000_000_345));
                assert_eq!(m.frame_id, frame);
                assert_eq!(m.angular_velocity, [0.1, -0.2, 0.3]);
                assert_eq!(m.linear_acceleration, [1.0, 2.0, 9.81]);
            }
        }
    }

    #[test]
    fn a_short_message_is_an_error_naming_the_field() {
        let buf = W::new(true).imu(1, 2, "imu", [0.0; 3], [0.0; 3]);
        let err = imu(&buf[..buf.len() - 8 * 9 - 1]).unwrap_err();
        assert!(
            matches!(
                err,
                CdrError::Truncated {
                    field: "linear_acceleration",
                    ..
                }
            ),
            "{err}"
        );
        assert!(matches!(imu(&[0, 1]), Err(CdrError::Truncated { .. })));
        assert_eq!(imu(&[0, 7, 0, 0]), Err(CdrError::Encapsulation(7)));
    }

    #[test]
    fn reads_magnetic_field() {
        let mut w = W::new(true);
        w.u32(5);
        w.u32(6);
        w.string("mag");
        for v in [2e-5, -3e-5, 4e-5] {
            w.f64(v);
        }
        for _ in 0..9 {
            w.f64(0.0);
        }
        let m = magnetic_field(&w.out).unwrap();
        assert_eq!(m.stamp.t_ns(), Some(5_000_000_006));
        assert_eq!(m.magnetic_field, [2e-5, -3e-5, 4e-5]);
    }

    #[test]
    fn a_time_before_the_epoch_has_no_t_ns() {
        assert_eq!(
            Stamp {
                sec: -1,
                nanosec: 0
            }
            .t_ns(),
            None
        );
    }
}
