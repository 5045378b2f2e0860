//! The instruction set the SIMD kernels use, detected once where a simulation is built and
//! passed to every kernel from there.
//!
//! Every path gives the same bits (the kernels' tests check it), so the choice changes only
//! the speed. An [`Isa`] above [`Isa::portable`] comes only from [`Isa::detect`] or
//! [`Isa::at_most`], which check the CPU: that is what makes the kernels' `unsafe` calls into
//! their `#[target_feature]` functions sound.

/// The widest lane path a kernel may take.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub(crate) enum Level {
    /// Four f64 lanes in plain arrays, any CPU.
    Portable,
    /// Four lanes in one AVX2 register, with FMA and POPCNT.
    Avx2,
    /// Eight lanes in one AVX-512 register (F and VL), with AVX2, FMA and POPCNT.
    Avx512,
}

/// An instruction set that the CPU running this process has.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Isa(Level);

impl Isa {
    /// The widest path this CPU supports.
    pub fn detect() -> Self {
        Self(detect_level())
    }

    /// The path that runs everywhere.
    pub fn portable() -> Self {
        Self(Level::Portable)
    }

    /// The widest path this CPU supports, but no wider than `name` ("portable", "avx2" or
    /// "avx512"); `None` for another name.
    pub fn at_most(name: &str) -> Option<Self> {
        let cap = match name {
            "portable" => Level::Portable,
            "avx2" => Level::Avx2,
            "avx512" => Level::Avx512,
            _ => return None,
        };
        Some(Self(detect_level().min(cap)))
    }

    /// The path's name, as [`Self::at_most`] takes it.
    pub fn name(self) -> &'static str {
        match self.0 {
            Level::Portable => "portable",
            Level::Avx2 => "avx2",
            Level::Avx512 => "avx512",
        }
    }

    /// The lane path, for a kernel's dispatch.
    pub(crate) fn level(self) -> Level {
        self.0
    }
}

impl Default for Isa {
    fn default() -> Self {
        Self::detect()
    }
}

#[cfg(target_arch = "x86_64")]
fn detect_level() -> Level {
    use std::arch::is_x86_feature_detected as has;
    let avx2 = has!("avx2") && has!("fma") && has!("popcnt");
    if avx2 && has!("avx512f") && has!("avx512vl") {
        Level::Avx512
    } else if avx2 {
        Level::Avx2
    } else {
        Level::Portable
    }
}

#[cfg(not(target_arch = "x86_64"))]
fn detect_level() -> Level {
    Level::Portable
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cap_never_widens_the_detected_path() {
        let widest = Isa::detect();
        for (name, cap) in [
            ("portable", Level::Portable),
            ("avx2", Level::Avx2),
            ("avx512", Level::Avx512),
        ] {
            let isa = Isa::at_most(name).unwrap();
            assert_eq!(isa.level(), widest.level().min(cap));
            assert_eq!(Isa::at_most(isa.name()), Some(isa));
        }
        assert_eq!(Isa::at_most("portable"), Some(Isa::portable()));
        assert_eq!(Isa::at_most("avx1024"), None);
    }
}
