//! Inputs set from outside a run between its steps: a loop closed in a script (the Python
//! package's stepper) or a co-simulation master (an FMU's inputs). Each torquer's input torque
//! (N m) is added to its profile (`Profile::Input`), each actuator's input force (N) to the
//! force of its law (the law module's `WithInputs`), in every solution and on both paths, so that
//! zero inputs give the model file's run. The values are kept as the bits of `f64` in atomics:
//! the laws and profiles that read them stay `Send + Sync`, and reading them neither locks nor
//! allocates.

use std::sync::atomic::{AtomicU64, Ordering};

/// The input torques of the torquers and forces of the actuators, in the model's order.
pub struct Inputs {
    torques: Vec<AtomicU64>,
    forces: Vec<AtomicU64>,
}

impl Inputs {
    /// `n_torques` torques and `n_forces` forces, all zero.
    pub fn new(n_torques: usize, n_forces: usize) -> Inputs {
        let zeros = |n: usize| (0..n).map(|_| AtomicU64::new(0.0f64.to_bits())).collect();
        Inputs {
            torques: zeros(n_torques),
            forces: zeros(n_forces),
        }
    }

    pub fn n_torques(&self) -> usize {
        self.torques.len()
    }

    pub fn n_forces(&self) -> usize {
        self.forces.len()
    }

    /// Torquer `i`'s input torque (N m).
    #[inline]
    pub fn torque(&self, i: usize) -> f64 {
        f64::from_bits(self.torques[i].load(Ordering::Relaxed))
    }

    /// Actuator `i`'s input force (N).
    #[inline]
    pub fn force(&self, i: usize) -> f64 {
        f64::from_bits(self.forces[i].load(Ordering::Relaxed))
    }

    pub fn set_torque(&self, i: usize, v: f64) {
        self.torques[i].store(v.to_bits(), Ordering::Relaxed);
    }

    pub fn set_force(&self, i: usize, v: f64) {
        self.forces[i].store(v.to_bits(), Ordering::Relaxed);
    }

    /// Input `i` of the list of all of them, the torques first, then the forces (the order of
    /// the FMU's inputs and of the Python stepper's).
    pub fn get(&self, i: usize) -> f64 {
        match i.checked_sub(self.n_torques()) {
            None => self.torque(i),
            Some(k) => self.force(k),
        }
    }

    /// Sets input `i` of that list.
    pub fn set(&self, i: usize, v: f64) {
        match i.checked_sub(self.n_torques()) {
            None => self.set_torque(i, v),
            Some(k) => self.set_force(k, v),
        }
    }
}

/// The sizes only: a model's `Debug` text keys the LQR designs (`solution::designs`), which do
/// not depend on the inputs' values at the moment.
impl std::fmt::Debug for Inputs {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "Inputs {{ torques: {}, forces: {} }}",
            self.torques.len(),
            self.forces.len()
        )
    }
}

/// Two inputs are the same when they are one object.
impl PartialEq for Inputs {
    fn eq(&self, other: &Inputs) -> bool {
        std::ptr::eq(self, other)
    }
}
