//! Perturbed models: seeded samples of a nominal model with per-body mass (inertia scaled with
//! it), centre-of-mass offsets and site offsets.
//!
//! Sample i draws from its own ChaCha8 stream (`seed`, stream i), so the first S samples are the
//! same whatever the count, and a different seed gives independent samples (held-out models).
//! For each perturbed body, in body order: the mass factor `1 + mass_spread · U(−1, 1)`, then the
//! COM offset `com_spread · U(−1, 1)³` (metres, body frame); then for each perturbed site the
//! offset `site_spread · U(−1, 1)³`. The inertia about the COM scales with the mass (same shape,
//! new density) and is not moved with the COM.

use super::EnsembleError;
use crate::model::Model;
use glam::DVec3;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// How much each parameter varies (uniformly, ± the spread), and which bodies and sites. The
/// problem file's `[robust]` table ([`RobustSpec`](super::file::RobustSpec)) names the same
/// five fields.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Perturbation {
    /// Relative mass spread: a factor in [1 − s, 1 + s] (0 ≤ s < 1).
    pub mass_spread: f64,
    /// COM offset per coordinate, metres.
    pub com_spread: f64,
    /// Site offset per coordinate, metres.
    pub site_spread: f64,
    /// Bodies to perturb; `None`: every body with positive mass.
    pub bodies: Option<Vec<String>>,
    /// Sites to move; `None`: every site.
    pub sites: Option<Vec<String>>,
}

/// One body's sampled parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BodySample {
    /// Index into the model's bodies, and its name.
    pub body: usize,
    /// The body's name.
    pub name: String,
    /// Mass factor (the inertia scales with it).
    pub mass_scale: f64,
    /// The resulting mass, kg.
    pub mass: f64,
    /// Added to the COM, body frame, metres.
    pub com_offset: [f64; 3],
}

/// One site's sampled offset (body frame, metres).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SiteSample {
    /// Index into the model's sites, and its name.
    pub site: usize,
    /// The site's name.
    pub name: String,
    /// Added to the site's position.
    pub offset: [f64; 3],
}

/// The sampled parameters of one model (what RESULT.json records).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelSample {
    /// The seed of the draw.
    pub seed: u64,
    /// i: the sample's ChaCha8 stream.
    pub index: usize,
    /// Per perturbed body, in body order.
    pub bodies: Vec<BodySample>,
    /// Per perturbed site.
    pub sites: Vec<SiteSample>,
}

impl ModelSample {
    /// The nominal model with these parameters applied (indices out of range are ignored: the
    /// sample belongs to another model).
    pub fn apply(&self, nominal: &Model) -> Model {
        let mut model = nominal.clone();
        for s in &self.bodies {
            if let Some(body) = model.bodies.get_mut(s.body) {
                body.inertia *= s.mass_scale;
                body.mass *= s.mass_scale;
                body.com += DVec3::from_array(s.com_offset);
            }
        }
        for s in &self.sites {
            if let Some(site) = model.sites.get_mut(s.site) {
                site.pos += DVec3::from_array(s.offset);
            }
        }
        model
    }
}

/// `names` (of `kind`s, the field `field`) name distinct members of `all`, and at least one
/// (`default` says what leaving the key out perturbs).
fn check_names<'a>(
    field: &str,
    names: &[String],
    (kind, default): (&str, &str),
    all: impl Iterator<Item = &'a str> + Clone,
) -> Result<(), EnsembleError> {
    if names.is_empty() {
        return Err(EnsembleError::invalid(
            field,
            format!(
                "is empty, so nothing would be perturbed; leave the key out to perturb {default}"
            ),
        ));
    }
    for (i, name) in names.iter().enumerate() {
        if !all.clone().any(|n| n == name) {
            let all: Vec<&str> = all.collect();
            return Err(EnsembleError::invalid(
                format!("{field}[{i}]"),
                format!(
                    "the model has no {kind} '{name}' (it has: {})",
                    all.join(", ")
                ),
            ));
        }
        if names[..i].contains(name) {
            return Err(EnsembleError::invalid(
                format!("{field}[{i}]"),
                format!("lists '{name}' twice (it would be perturbed twice)"),
            ));
        }
    }
    Ok(())
}

impl Perturbation {
    /// Checks the spreads, and that the named bodies and sites exist, are distinct and are not
    /// an empty list.
    pub fn validate(&self, model: &Model) -> Result<(), EnsembleError> {
        let check = |field: &str, x: f64, upper: f64| {
            if !(x.is_finite() && x >= 0.0 && x < upper) {
                return Err(EnsembleError::invalid(
                    format!("robust.{field}"),
                    format!("must be a number in [0, {upper}), got {x}"),
                ));
            }
            Ok(())
        };
        check("mass_spread", self.mass_spread, 1.0)?;
        check("com_spread", self.com_spread, f64::INFINITY)?;
        check("site_spread", self.site_spread, f64::INFINITY)?;
        let bodies: Vec<&str> = model.bodies.iter().map(|b| b.name.as_str()).collect();
        let sites: Vec<&str> = model.sites.iter().map(|s| s.name.as_str()).collect();
        for (field, names, kind, all) in [
            (
                "robust.bodies",
                &self.bodies,
                ("body", "every body with mass"),
                bodies,
            ),
            ("robust.sites", &self.sites, ("site", "every site"), sites),
        ] {
            if let Some(names) = names {
                check_names(field, names, kind, all.into_iter())?;
            }
        }
        Ok(())
    }

    /// The bodies and the sites that vary (indices), as [`Perturbation::sample`] draws them.
    fn perturbed(&self, model: &Model) -> (Vec<usize>, Vec<usize>) {
        let bodies = match &self.bodies {
            Some(names) => names.iter().filter_map(|n| model.body_index(n)).collect(),
            None => (0..model.bodies.len())
                .filter(|&b| model.bodies[b].mass > 0.0)
                .collect(),
        };
        let sites = match &self.sites {
            Some(names) => names.iter().filter_map(|n| model.site_index(n)).collect(),
            None => (0..model.sites.len()).collect(),
        };
        (bodies, sites)
    }

    /// Whether a sample can differ from `model`: a positive mass or COM spread on some body,
    /// or a positive site spread on some site.
    pub fn varies(&self, model: &Model) -> bool {
        let (bodies, sites) = self.perturbed(model);
        (!bodies.is_empty() && (self.mass_spread > 0.0 || self.com_spread > 0.0))
            || (!sites.is_empty() && self.site_spread > 0.0)
    }

    /// `count` samples of `nominal`, reproducible from `seed`.
    ///
    /// # Example
    ///
    /// ```
    /// use dircol::ensemble::sampling::Perturbation;
    ///
    /// let model = dircol::model::load(concat!(env!("CARGO_MANIFEST_DIR"), "/models/cartpole.xml"))
    ///     .unwrap();
    /// let spread = Perturbation { mass_spread: 0.2, bodies: Some(vec!["pole".into()]), ..Default::default() };
    /// let samples = spread.sample(&model, 8, 7).unwrap();
    /// assert_eq!(samples, spread.sample(&model, 8, 7).unwrap());
    /// let pole = &samples[0].bodies[0];
    /// assert!((0.24..=0.36).contains(&pole.mass));
    /// ```
    pub fn sample(
        &self,
        nominal: &Model,
        count: usize,
        seed: u64,
    ) -> Result<Vec<ModelSample>, EnsembleError> {
        self.validate(nominal)?;
        let (bodies, sites) = self.perturbed(nominal);
        // random_range(−s..s) needs s > 0; a zero spread draws nothing.
        let uniform = |rng: &mut ChaCha8Rng, s: f64| {
            if s > 0.0 {
                rng.random_range(-s..s)
            } else {
                0.0
            }
        };
        let vec3 =
            |rng: &mut ChaCha8Rng, s: f64| [uniform(rng, s), uniform(rng, s), uniform(rng, s)];
        Ok((0..count)
            .map(|index| {
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                rng.set_stream(index as u64);
                let bodies = bodies
                    .iter()
                    .map(|&b| {
                        let mass_scale = 1.0 + uniform(&mut rng, self.mass_spread);
                        BodySample {
                            body: b,
                            name: nominal.bodies[b].name.clone(),
                            mass_scale,
                            mass: nominal.bodies[b].mass * mass_scale,
                            com_offset: vec3(&mut rng, self.com_spread),
                        }
                    })
                    .collect();
                let sites = sites
                    .iter()
                    .map(|&s| SiteSample {
                        site: s,
                        name: nominal.sites[s].name.clone(),
                        offset: vec3(&mut rng, self.site_spread),
                    })
                    .collect();
                ModelSample {
                    seed,
                    index,
                    bodies,
                    sites,
                }
            })
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::random::random_tree;

    #[test]
    fn samples_are_prefix_stable_and_change_with_the_seed() {
        let model = random_tree(4, 1);
        let p = Perturbation {
            mass_spread: 0.3,
            com_spread: 0.02,
            site_spread: 0.01,
            ..Default::default()
        };
        let a = p.sample(&model, 10, 5).unwrap();
        let b = p.sample(&model, 4, 5).unwrap();
        assert_eq!(&a[..4], &b[..]);
        assert_ne!(a, p.sample(&model, 10, 6).unwrap());
        for s in &a {
            let m = s.apply(&model);
            for (bs, body) in s.bodies.iter().zip(&m.bodies) {
                assert!((bs.mass_scale - 1.0).abs() <= 0.3);
                assert!((body.mass - bs.mass).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn bad_spreads_are_named() {
        let model = random_tree(2, 1);
        let p = Perturbation {
            mass_spread: 1.5,
            ..Default::default()
        };
        let e = p.sample(&model, 1, 0).unwrap_err().to_string();
        assert!(e.contains("robust.mass_spread"), "{e}");
    }
}
