//! The stages of [`Simulation::step`], in pipeline order, and the helpers they share.

use super::*;

impl Simulation {
    /// Stage 1: half kick, drift, rotate; returns the displacements' [`Drift`] since the last
    /// Verlet build, summarised in the same pass for the staleness test of stage 2.
    pub(super) fn integrate_first_half(&mut self) -> Drift {
        let p = &mut self.particles;
        let stage = FirstHalf {
            f: &p.f,
            t: &p.t,
            inv_mass: &p.inv_mass,
            inv_inertia: &p.inv_inertia,
            reference: self.contacts.reference(),
            clearance: self.contacts.clearance(),
            shift: self.contacts.shift(),
            dt: self.params.run.time_step_s,
            isa: self.isa,
        };
        let parts: Vec<Drift> =
            p.x.par_chunks_mut(CHUNK)
                .zip(p.q.par_chunks_mut(CHUNK))
                .zip(p.v.par_chunks_mut(CHUNK).zip(p.w.par_chunks_mut(CHUNK)))
                .enumerate()
                .with_max_len(TASK_CHUNKS)
                .map(|(c, ((x, q), (v, w)))| stage.run_chunk(c * CHUNK, (x, q, v, w)))
                .collect();
        parts.into_iter().fold(Drift::default(), Drift::merge)
    }

    /// Rebuilds the contact candidates now (for timing the rebuild; a run rebuilds by itself).
    #[doc(hidden)]
    pub fn rebuild_neighbors_for_bench(&mut self) {
        self.rebuild_neighbors();
    }

    /// Stage 2: rebuild the contact candidates when stale (from stage 1's `drift`); true when
    /// rebuilt.
    pub(super) fn update_neighbors(&mut self, drift: &Drift) -> bool {
        // No particle can have moved farther than the speed bound allows since the build (the
        // positions are those of the next step, and one step more is slack).
        let dt = self.params.run.time_step_s;
        let reach = self.speed_bound * (self.time + 2.0 * dt - self.built_at);
        if self.fault.is_none() && !drift.within(reach) {
            self.fault = Some(format!(
                "a particle moved farther than {reach:e} m since t = {:e} s, which no particle \
                 can at the {:e} m/s that the run's energy allows",
                self.built_at, self.speed_bound
            ));
        }
        if self.fault.is_some() {
            // A diverged state is not binned: its cells could number beyond counting.
            return false;
        }
        let stale = self.contacts.observe(drift, self.growth_reserve);
        if stale {
            self.rebuild_neighbors();
            self.built_at = self.time + dt;
        }
        stale
    }

    /// The bond stage's chunks and where its second ends' shares go.
    pub fn bond_layout(&self) -> &BondLayout {
        &self.bond_layout
    }

    /// From now on, the bond stage's buffer layout whatever the numbering (tests compare it
    /// with the rows layout; the results differ only in the order of the force sums).
    #[doc(hidden)]
    pub fn use_buffer_layout(&mut self) {
        self.buffer_only = true;
        self.lay_out_bonds();
    }

    /// Plans the bond stage's chunks for the current slots and sizes its rows or its buffer
    /// (allocates: only when the sample is set up and after a compaction).
    pub(super) fn lay_out_bonds(&mut self) {
        let n = self.particles.len();
        self.bond_incidence = SecondEnds::build(n, &self.bonds.j);
        self.bond_layout = if self.buffer_only {
            BondLayout::buffer(&self.bonds.i, n)
        } else {
            BondLayout::plan(&self.bonds.i, &self.bonds.j, n)
        };
        if self.bond_layout.rows() {
            let spans = &self.bond_layout.spans;
            self.bond_rows = spans
                .iter()
                .map(|&(a, b)| vec![Row::default(); b - a])
                .collect();
            self.bond_buffer = Vec::new();
        } else {
            self.bond_rows = Vec::new();
            self.bond_buffer = vec![EndForce::default(); self.bonds.len()];
        }
    }

    /// Builds the Verlet list of the pairs that have no bond slot. Once more than
    /// [`COMPACT_FRACTION`] of the slots are broken, they are compacted out first and their
    /// pairs, if close, join the list; until then a broken slot keeps its pair's contact.
    pub(super) fn rebuild_neighbors(&mut self) {
        let broken = self.bonds.broken.iter().filter(|&&b| b).count();
        if broken as f64 > COMPACT_FRACTION * self.bonds.len() as f64 {
            self.bonds.compact();
            self.lay_out_bonds();
        }
        // Slots are sorted by first end (pairs come with i < j), so each particle's second ends
        // are one run of `bonds.j`, from offsets[i] to offsets[i + 1].
        let n = self.particles.len();
        let b = &self.bonds;
        let mut offsets = vec![0u32; n + 1];
        for &i in &b.i {
            offsets[i as usize + 1] += 1;
        }
        for k in 0..n {
            offsets[k + 1] += offsets[k];
        }
        // Intact bonds per particle, as first end and as second end.
        let ends = &self.bond_incidence;
        let intact: Vec<u8> = (0..n)
            .into_par_iter()
            .with_min_len(CHUNK)
            .map(|p| {
                let first = (offsets[p]..offsets[p + 1]).filter(|&k| !b.broken[k as usize]);
                let second = ends.slots(p).iter().filter(|&&k| !b.broken[k as usize]);
                u8::try_from(first.count() + second.count()).unwrap_or(u8::MAX)
            })
            .collect();
        let (partners, held) = (&b.j, &self.held);
        // While radii grow, no particle is free: the clearance of a free one leaves no room
        // for the growth reserve.
        let growing = self.growth_reserve > 0.0;
        self.contacts = VerletList::build_with_clearance(
            &self.particles.x,
            &self.particles.radius,
            self.skin,
            |i, j| {
                partners[offsets[i] as usize..offsets[i + 1] as usize].contains(&(j as u32))
                    || (!held.is_empty() && held[i] && held[j])
            },
            |p| !growing && intact[p] <= LOOSE_BONDS,
            self.isa,
        );
        if !self.built_radius.is_empty() {
            self.built_radius.clone_from(&self.particles.radius);
        }
        self.contact_buffer
            .resize(self.contacts.len(), PairForce::default());
    }

    /// Stage 3: every bond slot ([`crate::dem::kernels::bond_stage`]): beam law and breaking rule of intact
    /// bonds, and the Hertz contact of the slot's pair. Returns (energy released by bonds broken
    /// now, energy of the bonds still intact where wanted, contact energy, dissipated power,
    /// contacts).
    ///
    /// A bond that meets the rule at step n+1 exerts no force in the second half kick: in
    /// velocity Verlet it stopped acting at the half step. The energy it releases is therefore
    /// its energy at t_(n+1/2), U(x_(n+1)) + (dt/2) [F_j . (v_j - v_i) + T_i . w_i + T_j . w_j]
    /// with the half-step velocities (first order in dt), which keeps the energy balance closed
    /// while bonds break. `dt` is 0 when priming the forces at t = 0.
    pub(super) fn compute_bonds(&mut self, dt: f64, bond_energy: BondEnergy) -> BondTotals {
        // Out of the particles while the stage reads them (the buffer layout writes them).
        let (mut force, mut torque) = (
            std::mem::take(&mut self.particles.f),
            std::mem::take(&mut self.particles.t),
        );
        let wanted = bond_energy == BondEnergy::Sum;
        let stage = BondStage {
            sum_energy: wanted,
            ..BondStage::new(
                &self.particles,
                &self.bonds,
                &self.particle_coeff,
                &self.params,
                dt,
                self.isa,
            )
        };
        let layout = &self.bond_layout;
        let parts: Vec<ChunkResult> = if layout.rows() {
            // Both ends' shares go to the chunks' rows, which the gather (stage 5) sums. Every
            // chunk is a task of its own (`with_max_len(1)`): rayon would otherwise run chunks
            // that were never stolen as one sequential leaf, and the thread that ends first
            // would wait on a leaf of several chunks (there are only 16). Which thread runs a
            // chunk changes no result.
            self.bond_rows
                .par_iter_mut()
                .zip(layout.chunks.par_windows(2))
                .zip(layout.spans.par_iter())
                .with_max_len(1)
                .map(|((rows, w), &(lo, _))| {
                    let sums = Sums::Rows { first: lo, rows };
                    stage.run_chunk(w[0].0, w[1].0 - w[0].0, sums)
                })
                .collect()
        } else {
            // The first-end sums go straight to the particles' force and torque, whose values
            // of the last step stage 1 has used; the gather adds the buffer's second ends.
            let mut units = Vec::with_capacity(layout.chunks.len());
            let (mut out, mut f, mut t) =
                (&mut self.bond_buffer[..], &mut force[..], &mut torque[..]);
            for w in layout.chunks.windows(2) {
                let (slots, owned) = (w[1].0 - w[0].0, w[1].1 - w[0].1);
                let (o, o_rest) = std::mem::take(&mut out).split_at_mut(slots);
                let (fo, f_rest) = std::mem::take(&mut f).split_at_mut(owned);
                let (to, t_rest) = std::mem::take(&mut t).split_at_mut(owned);
                (out, f, t) = (o_rest, f_rest, t_rest);
                units.push((w[0], o, fo, to));
            }
            units
                .into_par_iter()
                .map(|((first, p), out, force, torque)| {
                    let owned = Owned {
                        first: p,
                        force,
                        torque,
                    };
                    stage.run_chunk(first, out.len(), Sums::Buffer { out, owned })
                })
                .collect()
        };
        self.particles.f = force;
        self.particles.t = torque;
        let (mut released, mut stored, mut energy, mut power) = (0.0, 0.0, 0.0, 0.0);
        let mut count = 0;
        for part in parts {
            released += part.released;
            stored += part.bond_energy;
            energy += part.contact_energy;
            power += part.dissipation;
            count += part.contacts;
            for (b, mode) in part.broke {
                self.bonds.broken[b as usize] = true;
                self.new_breaks.push((b, mode));
            }
        }
        BondTotals {
            released,
            stored: wanted.then_some(stored),
            contact_energy: energy,
            dissipation: power,
            contacts: count,
        }
    }

    /// Elastic energy stored in the intact bonds, J (a deterministic chunked sum).
    pub fn bond_energy(&self) -> f64 {
        let (x, q, b) = (&self.particles.x, &self.particles.q, &self.bonds);
        let parts: Vec<f64> = (0..b.len().div_ceil(CHUNK))
            .into_par_iter()
            .map(|c| {
                (c * CHUNK..((c + 1) * CHUNK).min(b.len()))
                    .filter(|&k| !b.broken[k])
                    .map(|k| {
                        beam_bond(&b.geometry(k, x, q), b.rest_length[k], &b.stiffness(k)).energy
                    })
                    .sum::<f64>()
            })
            .collect();
        parts.iter().sum()
    }

    /// Stage 4: Hertz law of every candidate pair, in SIMD lanes ([`crate::dem::kernels::contact_stage`]).
    /// Returns (energy, dissipated power, contacts).
    pub(super) fn compute_contacts(&mut self) -> ContactTotals {
        let p = &self.particles;
        let stage = ContactStage {
            x: &p.x,
            v: &p.v,
            w: &p.w,
            radius: &p.radius,
            first: &self.contacts.first,
            second: &self.contacts.second,
            contact: &self.particle_coeff,
            isa: self.isa,
        };
        let parts: Vec<ContactSums> = self
            .contact_buffer
            .par_chunks_mut(CHUNK)
            .enumerate()
            .with_max_len(TASK_CHUNKS)
            .map(|(c, out)| stage.run_chunk(c * CHUNK, out))
            .collect();
        parts
            .into_iter()
            .map(|b| ContactTotals {
                energy: b.energy,
                dissipation: b.dissipation,
                contacts: b.contacts,
                ..ContactTotals::default()
            })
            .fold(ContactTotals::default(), ContactTotals::add)
    }

    /// Stage 5: total force and torque per particle (bonds, contacts, plate), then the second
    /// half kick when `kick`. Returns the plate's share of the ledger.
    pub(super) fn gather_and_kick(&mut self, kick: bool) -> ContactTotals {
        let half_dt = 0.5 * self.params.run.time_step_s;
        let p = &mut self.particles;
        let (x, radius, inv_mass, inv_inertia) = (&p.x, &p.radius, &p.inv_mass, &p.inv_inertia);
        let (bond_inc, bond_buf) = (&self.bond_incidence, &self.bond_buffer);
        let bond_rows = BondRows::new(&self.bond_layout.spans, &self.bond_rows);
        let (contact_inc, contact_buf) = (&self.contacts.incidence, &self.contact_buffer);
        let plate = &self.plate_coeff;
        let (lower, upper) = (self.boundary.lower(), self.boundary.upper());
        // Static friction advances its springs by a whole step (the forces at t = 0 only
        // evaluate them).
        let (factor, spring_dt) = (self.shear_factor, if kick { 2.0 * half_dt } else { 0.0 });
        // The springs' chunks, or none without static friction (whose loop then never
        // touches them).
        let chunks = p.v.len().div_ceil(CHUNK);
        let springs = match factor {
            Some(_) => Either::Left(self.surface_shear.par_chunks_mut(CHUNK).map(Some)),
            None => Either::Right((0..chunks).into_par_iter().map(|_| None)),
        };
        let parts: Vec<ContactTotals> = p
            .v
            .par_chunks_mut(CHUNK)
            .zip(p.w.par_chunks_mut(CHUNK))
            .zip(p.f.par_chunks_mut(CHUNK).zip(p.t.par_chunks_mut(CHUNK)))
            .zip(springs)
            .enumerate()
            .with_max_len(TASK_CHUNKS)
            .map(|(c, (((v, w), (f, t)), mut shear))| {
                let (mut energy, mut power, mut force, mut count) = (0.0, 0.0, 0.0, 0);
                let (mut overlap, mut upper_force, mut upper_power): (f64, f64, f64) =
                    (0.0, 0.0, 0.0);
                let mut cover = bond_rows.cursor(c * CHUNK);
                for k in 0..v.len() {
                    let a = c * CHUNK + k;
                    contact_inc.prefetch(a + PREFETCH_AHEAD, contact_buf);
                    let (fb, tb) = if let Some(cover) = cover.as_mut() {
                        cover.sum(a)
                    } else {
                        // f and t hold the first-end bond sums of stage 3.
                        bond_inc.prefetch(a + PREFETCH_AHEAD, bond_buf);
                        bond_inc.gather(a, bond_buf, (f[k], t[k]))
                    };
                    let (fc, tc) = contact_inc.gather(a, contact_buf);
                    let (mut fa, mut ta) = (fb + fc, tb + tc);
                    let body = Body {
                        x: x[a],
                        v: v[k],
                        w: w[k],
                        r: radius[a],
                    };
                    let (lower_spring, upper_spring) = match shear.as_deref_mut() {
                        Some(s) => {
                            let [lower, upper] = &mut s[k];
                            let factor = factor.unwrap_or_default();
                            let spring = |shear| Spring {
                                shear,
                                factor,
                                dt: spring_dt,
                            };
                            (Some(spring(lower)), Some(spring(upper)))
                        }
                        None => (None, None),
                    };
                    // The surfaces touched, the plate (or wall) first, then the upper platen.
                    let hits = [
                        lower
                            .contact(&body, plate, lower_spring)
                            .map(|r| (lower, r)),
                        upper
                            .and_then(|up| up.contact(&body, plate, upper_spring).map(|r| (up, r))),
                    ];
                    // The dissipative forces of the surfaces and their torques, whose power
                    // is booked at the full-step velocity (see below).
                    let (mut fd, mut td) = (DVec3::ZERO, DVec3::ZERO);
                    for (side, (surface, r)) in hits
                        .iter()
                        .enumerate()
                        .filter_map(|(k, h)| h.as_ref().map(|h| (k, h)))
                    {
                        fa += r.force_j;
                        ta += r.torque_j;
                        fd += r.dissipative_force_j;
                        td += r.torque_j;
                        energy += r.energy;
                        power += r.dissipation;
                        count += 1;
                        overlap = overlap.max(surface.overlap(body.x, body.r) / body.r);
                        if side == 0 {
                            force += r.normal_force;
                        } else {
                            upper_force += r.normal_force;
                            upper_power += r.force_j.dot(surface.velocity());
                        }
                    }
                    // A force F_n kicks the particle over the half-steps on both sides of
                    // t_n, so its work is F_n . v_n dt with v_n = v_(n-1/2) + F dt / (2 m):
                    // booked at the half-step velocity alone, a friction that decelerates
                    // an element by a large fraction of its speed a step (squeezed between
                    // a platen and the ball) would count |F|^2 dt^2 / (2 m) too much loss
                    // every step. The contact point's velocity moves by the half kick of
                    // the total force and torque; the surfaces' torques are their
                    // dissipative forces' (about the contact point's arm).
                    if fd != DVec3::ZERO || td != DVec3::ZERO {
                        power -= (fd.dot(fa) * inv_mass[a] + td.dot(ta) * inv_inertia[a]) * half_dt;
                    }
                    f[k] = fa;
                    t[k] = ta;
                    if kick {
                        half_kick(
                            &mut v[k],
                            &mut w[k],
                            fa,
                            ta,
                            inv_mass[a],
                            inv_inertia[a],
                            half_dt,
                        );
                    }
                }
                ContactTotals {
                    energy,
                    dissipation: power,
                    force,
                    contacts: count,
                    overlap,
                    upper_force,
                    upper_power,
                }
            })
            .collect();
        parts
            .into_iter()
            .fold(ContactTotals::default(), ContactTotals::add)
    }

    /// Stage 6: events for the bonds broken this step (their slots are compacted out at a
    /// later neighbor rebuild).
    pub(super) fn record_breaks(&mut self) {
        if self.new_breaks.is_empty() {
            return;
        }
        let (b, x, x0) = (&self.bonds, &self.particles.x, &self.initial_positions);
        for &(k, mode) in &self.new_breaks {
            let k = k as usize;
            let (i, j) = (b.i[k] as usize, b.j[k] as usize);
            let (xi, xj) = (x[i], x[j]);
            self.breaks.push(BreakEvent {
                time: self.time,
                bond: b.id[k],
                midpoint: 0.5 * (xi + xj),
                initial_midpoint: 0.5 * (x0[i] + x0[j]),
                direction: (xj - xi).normalize_or_zero(),
                label: b.label[k],
                mode,
            });
        }
        self.new_breaks.clear();
    }
}
