//! The physical laws of the model, one file each, with their equations in the module docs
//! (MODEL.md): the beam-truss bond and its breaking rule ([`beam`]), the Hertz contact
//! ([`hertz`]), the plate's and the platens' ([`plate`]) with their optional static friction
//! ([`static_friction`]), the confining wall's ([`wall`]), the Weibull thresholds
//! ([`thresholds`]), and the integrator's stability estimate ([`stability`]).

pub mod beam;
pub mod hertz;
pub mod plate;
pub mod stability;
pub mod static_friction;
pub mod thresholds;
pub mod wall;
