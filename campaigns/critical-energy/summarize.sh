#!/usr/bin/env bash
# The critical-energy study's tables from its campaign folders: one row per run, with the share
# of bending breaks, as CSV on stdout. Usage: summarize.sh runs/kc-screen [runs/kc-confirm ...]
set -euo pipefail
echo "campaign,sample,energy_j,realization,seed,velocity_m_s,largest_fragment_mass_fraction,m21,n_fragments,broken_fraction,bending_break_share,energy_balance_error,end_reason,simulated_time_us,wall_time_s"
for dir in "$@"; do
    sqlite3 -csv "$dir/campaign.sqlite" "
        select '$(basename "$dir")', r.sample, r.energy_j, r.realization, r.seed,
               round(r.velocity_m_s, 2), round(r.largest_fragment_mass_fraction, 4),
               printf('%.3e', r.m21), r.n_fragments, round(r.broken_fraction, 4),
               round(avg(b.mode = 'bending'), 4), printf('%.1e', r.energy_balance_error),
               r.end_reason, round(r.simulated_time_s * 1e6, 1), round(r.wall_time_s, 1)
        from runs r left join breaks b on b.run_id = r.id
        where r.status = 'ok'
        group by r.id order by r.sample, r.energy_j, r.realization"
done
