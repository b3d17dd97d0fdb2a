//! Cohesive bonds: creation at activation and on new contacts (see [`lifecycle`]); breaking is decided by
//! the contact law.

pub mod lifecycle;
