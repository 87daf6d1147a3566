//! Actuator delay: a command takes effect a fixed number of physics steps after it is given.
//!
//! A ring buffer of the last `N` commands: each physics step pushes the newest command and
//! applies the one given `N` steps before (`N = 0` applies the newest at once). At a reset
//! the line is filled with the idle command (motor at its minimum, steering straight), so a
//! car that has just been placed holds still for the first `N` steps, as a real car whose
//! first command is still on its way.

use crate::config::VehicleParams;
use crate::vehicle::Control;

/// A delay line of `N` physics steps for one car's commands.
#[derive(Clone, Debug, PartialEq)]
pub struct ActuatorDelay {
    queue: Vec<Control>,
    head: usize,
}

impl ActuatorDelay {
    /// A delay of `steps` physics steps, filled with [`ActuatorDelay::idle`].
    pub fn new(steps: u32, params: &VehicleParams) -> Self {
        ActuatorDelay {
            queue: vec![Self::idle(params); steps as usize],
            head: 0,
        }
    }

    /// The command a reset car holds: motor at `min_motor`, steering straight.
    pub fn idle(params: &VehicleParams) -> Control {
        Control {
            motor: params.min_motor,
            steer: 0.0,
        }
    }

    /// The delay, physics steps.
    pub fn steps(&self) -> usize {
        self.queue.len()
    }

    /// Refills the line with the idle command (at an episode's reset).
    pub fn reset(&mut self, params: &VehicleParams) {
        self.queue.fill(Self::idle(params));
        self.head = 0;
    }

    /// Gives `command` now and returns the command to apply this physics step: the one given
    /// [`ActuatorDelay::steps`] steps ago.
    pub fn push(&mut self, command: Control) -> Control {
        if self.queue.is_empty() {
            return command;
        }
        let out = std::mem::replace(&mut self.queue[self.head], command);
        self.head = (self.head + 1) % self.queue.len();
        out
    }
}
