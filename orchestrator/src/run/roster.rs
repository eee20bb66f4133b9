//! The roster's bookkeeping, without IPC: the log of every roster entry of
//! the run with its running epoch (a robot that connects late is sent it
//! all), and the checks a UAV's join must pass before the orchestrator
//! opens its services (id, room, cost, patrol, sensor).

use ipc::{
    Announce, AnnounceStatus, GRID_SENSOR, IpcError, PatrolKind, PatrolWire, RosterChange,
    RosterEntry, SensorWire,
};
use shared::grid::{self, GridWorld};
use shared::problem::Problem;
use shared::select::SelectionPolicy;

/// What a joined UAV is: its source ([`GRID_SENSOR`] or a declared
/// source's index + 1), its sensor and its resolved patrol.
pub(super) type Details = (u32, SensorWire, PatrolWire);

/// Every roster entry of the run, in order, and whether the robot listens.
#[derive(Default)]
pub(super) struct RosterLog {
    epoch: u64,
    log: Vec<RosterEntry>,
    /// The robot is connected to the roster updates: new entries are sent.
    subscribed: bool,
}

impl RosterLog {
    /// The epoch of the newest entry (0: none yet).
    pub(super) fn epoch(&self) -> u64 {
        self.epoch
    }

    /// Every entry so far.
    pub(super) fn entries(&self) -> &[RosterEntry] {
        &self.log
    }

    /// Whether new entries go to the robot.
    pub(super) fn subscribed(&self) -> bool {
        self.subscribed
    }

    /// The robot listens (or, at the end, no longer does).
    pub(super) fn set_subscribed(&mut self, subscribed: bool) {
        self.subscribed = subscribed;
    }

    /// Appends the next entry: `change` of UAV `uav_id`, in effect from
    /// `step` of `episode`; a departure carries no cost, source, sensor or
    /// patrol.
    pub(super) fn record(
        &mut self,
        change: RosterChange,
        uav_id: u32,
        (episode, step): (u64, u64),
        cost: f64,
        details: Option<Details>,
    ) -> Result<RosterEntry, IpcError> {
        let (source, sensor, patrol) = details.unwrap_or((
            GRID_SENSOR,
            SensorWire {
                fov: 0,
                reserved: 0,
                hit: 0.0,
                in_view_other: 0.0,
            },
            PatrolWire::fixed(0)?,
        ));
        let entry = RosterEntry {
            epoch: self.epoch + 1,
            change: change.code(),
            uav_id,
            source,
            reserved: 0,
            episode,
            step,
            cost,
            sensor,
            patrol,
        };
        self.epoch += 1;
        self.log.push(entry);
        Ok(entry)
    }
}

/// The checks of a join that need no IPC: a new id, room in the swarm
/// (`attached` UAVs of at most `max_uavs`), a valid cost, then on a grid a
/// patrol on the map (a named ring resolved) and a sensor that fits the grid
/// there, on a model file one of its declared sources, read from the same
/// files, with its own id and cost. The resolved patrol, or why the join is
/// refused.
pub(super) fn admit(
    a: &Announce,
    known: bool,
    attached: usize,
    max_uavs: usize,
    problem: &Problem,
) -> Result<PatrolWire, (AnnounceStatus, String)> {
    let id = a.uav_id;
    if id > shared::limits::MAX_UAV_ID {
        return Err((
            AnnounceStatus::BadSensor,
            format!(
                "id {id} is reserved; ids are in 0..={} (limits::MAX_UAV_ID)",
                shared::limits::MAX_UAV_ID
            ),
        ));
    }
    if known {
        return Err((
            AnnounceStatus::DuplicateId,
            format!("id {id} is attached already"),
        ));
    }
    if attached >= max_uavs {
        return Err((
            AnnounceStatus::SwarmFull,
            format!("the swarm is full ({max_uavs} UAVs)"),
        ));
    }
    if let Err(e) = shared::scenario::check_cost("cost", a.cost) {
        return Err((AnnounceStatus::BadSensor, e.to_string()));
    }
    let grid = match problem {
        Problem::Grid(grid) if a.source == GRID_SENSOR => grid,
        Problem::Grid(_) => {
            return Err((
                AnnounceStatus::WrongSource,
                format!(
                    "it serves declared source {} of a model file, but this run is a grid scenario's",
                    a.source
                ),
            ));
        }
        Problem::File(file) => return admit_declared(a, file),
    };
    let patrol = resolve_patrol(grid, &a.patrol).map_err(|why| (AnnounceStatus::BadPatrol, why))?;
    let sensor = a.sensor.to_sensor();
    let first = patrol.position(0).unwrap_or(0);
    if let Err(e) = grid::uav_source_on(grid.width(), grid.height(), &sensor, first) {
        return Err((AnnounceStatus::BadSensor, e.to_string()));
    }
    Ok(patrol)
}

/// The selection caps on the roster a join would make. A policy that takes
/// or searches sets whole (`optimal`, `random-K`: not
/// [`SelectionPolicy::caps_its_own_set`]) must stay within them on every UAV
/// attached (suspended ones too: they may answer again) and the joiner, by
/// the check the run's start applied to the scenario's UAVs
/// ([`shared::scenario::check_join_on`]); a join that would pass them is
/// refused, so that the robot's selection never fails mid-run and `optimal`
/// stays the exact optimum it is reported as. The greedy policies cap their
/// own sets, so under them no join is refused for this.
/// `roster`: `(cost, source, fov)` of each attached UAV.
pub(super) fn within_selection_caps(
    policy: &SelectionPolicy,
    budget: f64,
    problem: &Problem,
    roster: impl Iterator<Item = (f64, u32, usize)>,
    joiner: &Announce,
) -> Result<(), (AnnounceStatus, String)> {
    if policy.caps_its_own_set() {
        return Ok(());
    }
    let joining = (joiner.cost, joiner.source, joiner.sensor.fov as usize);
    let sources: Vec<(f64, usize)> = roster
        .chain(std::iter::once(joining))
        .map(|(cost, source, fov)| (cost, problem.reading_classes(source, fov).unwrap_or(1)))
        .collect();
    let n = problem.task().pomdp().n_states();
    shared::scenario::check_join_on(&sources, n, policy, budget)
        .map_err(|why| (AnnounceStatus::SelectionCap, why))
}

/// A model file's UAV: one of the run's declared sources, from the same
/// model and sources files, announced with the file's id and cost.
fn admit_declared(
    a: &Announce,
    file: &shared::task::FileTask,
) -> Result<PatrolWire, (AnnounceStatus, String)> {
    let wrong = |why: String| Err((AnnounceStatus::WrongSource, why));
    let declared = &file.sources().sources;
    let Some(spec) = (a.source as usize)
        .checked_sub(1)
        .and_then(|k| declared.get(k))
    else {
        return wrong(format!(
            "this run is a model file's: a UAV must serve one of its {} declared sources (uav-swarm --pomdp FILE --sources FILE --source NAME)",
            declared.len()
        ));
    };
    if a.fingerprint != file.fingerprint() {
        return wrong(format!(
            "it read another model or sources file than the run's (fingerprint {:016x}, the run's {:016x}): start it with the orchestrator's --pomdp and --sources",
            a.fingerprint,
            file.fingerprint()
        ));
    }
    if spec.id != a.uav_id || spec.cost.to_bits() != a.cost.to_bits() {
        return wrong(format!(
            "source {:?} is id {} at cost {}, announced as id {} at cost {}",
            spec.name, spec.id, spec.cost, a.uav_id, a.cost
        ));
    }
    PatrolWire::fixed(0).map_err(|e| (AnnounceStatus::WrongSource, e.to_string()))
}

/// A UAV's patrol on `grid`: a named ring looked up in the scenario, every
/// cell on the map.
pub(super) fn resolve_patrol(grid: &GridWorld, p: &PatrolWire) -> Result<PatrolWire, String> {
    let n = grid.n_cells();
    let resolved = match p.kind().map_err(|e| e.to_string())? {
        PatrolKind::NamedRing => {
            let name = p.ring_name();
            let ring = grid
                .scenario()
                .rings
                .iter()
                .find(|r| r.name == name)
                .ok_or_else(|| format!("the scenario has no ring named {name:?}"))?;
            PatrolWire::ring(&ring.cells, p.phase as usize).map_err(|e| e.to_string())?
        }
        PatrolKind::Ring | PatrolKind::Fixed => *p,
    };
    if resolved.cells().is_empty() {
        return Err("the patrol has no cells".into());
    }
    if let Some(c) = resolved.cells().iter().find(|&&c| usize::from(c) >= n) {
        return Err(format!("cell {c} is off the map (cells 0..={})", n - 1));
    }
    Ok(resolved)
}

#[cfg(test)]
mod tests {
    use super::*;
    use ipc::AnnounceKind;
    use shared::scenario::Scenario;

    fn grid() -> GridWorld {
        GridWorld::new(&Scenario::paper()).expect("the paper's grid")
    }

    fn join(id: u32, patrol: PatrolWire) -> Announce {
        let scenario = Scenario::paper();
        Announce {
            kind: AnnounceKind::Join.code(),
            uav_id: id,
            pid: 1,
            source: GRID_SENSOR,
            fingerprint: 0,
            cost: 1.0,
            sensor: SensorWire::from_sensor(&scenario.uav_sensor),
            patrol,
            inbox: ipc::InboxKind::RunPath.code(),
            reserved: 0,
        }
    }

    #[test]
    fn entries_are_numbered_from_one_and_kept_in_order() {
        let mut log = RosterLog::default();
        assert_eq!(log.epoch(), 0);
        let patrol = PatrolWire::fixed(5).expect("a patrol");
        let sensor = SensorWire::from_sensor(&Scenario::paper().uav_sensor);
        let joined = log
            .record(
                RosterChange::Joined,
                3,
                (0, 1),
                2.0,
                Some((GRID_SENSOR, sensor, patrol)),
            )
            .expect("an entry");
        let died = log
            .record(RosterChange::Died, 3, (1, 4), 0.0, None)
            .expect("an entry");
        assert_eq!((joined.epoch, died.epoch, log.epoch()), (1, 2, 2));
        assert_eq!(joined.change, RosterChange::Joined.code());
        assert_eq!((joined.cost, joined.patrol.cells()), (2.0, &[5u16][..]));
        assert_eq!((died.episode, died.step, died.sensor.fov), (1, 4, 0));
        let epochs: Vec<u64> = log.entries().iter().map(|e| e.epoch).collect();
        assert_eq!(epochs, [1, 2]);
        assert!(!log.subscribed());
    }

    #[test]
    fn a_named_ring_resolves_to_the_scenarios_cells() {
        let grid = grid();
        let ring = &grid.scenario().rings[0];
        let named = PatrolWire::named(&ring.name, 1).expect("a name");
        let resolved = resolve_patrol(&grid, &named).expect("resolved");
        let cells: Vec<usize> = resolved.cells().iter().map(|&c| usize::from(c)).collect();
        assert_eq!(cells, ring.cells);
        let unknown = PatrolWire::named("nowhere", 0).expect("a name");
        assert_eq!(
            resolve_patrol(&grid, &unknown).err(),
            Some("the scenario has no ring named \"nowhere\"".to_string())
        );
    }

    #[test]
    fn a_cell_off_the_map_is_refused() {
        let grid = grid();
        let n = grid.n_cells();
        let off = PatrolWire::fixed(n).expect("a patrol");
        assert_eq!(
            resolve_patrol(&grid, &off).err(),
            Some(format!("cell {n} is off the map (cells 0..={})", n - 1))
        );
    }

    #[test]
    fn a_join_past_the_selection_caps_is_refused_under_optimal_and_random_only() {
        let grid = Problem::Grid(Box::new(grid()));
        let mut cheap = join(50, PatrolWire::fixed(0).expect("a patrol"));
        cheap.cost = 1e-6;
        // The paper's view of side 3: 10 reading classes; 64 x 10^6 table
        // entries fit the cap of 2^26, 64 x 10^7 do not.
        let roster = |k: usize| (0..k).map(|_| (1e-6, GRID_SENSOR, 3));
        let check = |policy: &str, k: usize| {
            let policy: SelectionPolicy = policy.parse().expect("a policy");
            within_selection_caps(&policy, 2.0, &grid, roster(k), &cheap)
        };
        assert!(check("optimal", 5).is_ok());
        let (status, why) = check("optimal", 6).expect_err("a 7th cheap UAV");
        assert_eq!(status, AnnounceStatus::SelectionCap);
        assert_eq!(
            why,
            "with it, budget 2 affords up to 7 UAVs at once under policy optimal, whose joint readings need a table of up to 640000000 entries, more than the cap of 67108864 (limits::MAX_JOINT_ENTRIES)"
        );
        assert!(check("random-6", 6).is_ok());
        let (_, why) = check("random-7", 6).expect_err("random-7");
        assert!(
            why.starts_with("with it, budget 2 affords up to 7 UAVs"),
            "{why}"
        );
        // A costly joiner that the budget cannot add to the cheap set fits.
        let mut costly = cheap;
        costly.cost = 2.0;
        let policy = SelectionPolicy::Optimal;
        assert!(within_selection_caps(&policy, 2.0, &grid, roster(6), &costly).is_ok());
        // Count: optimal searches at most 20 candidates, whatever their cost.
        let (_, why) = within_selection_caps(&policy, 0.0, &grid, roster(20), &costly)
            .expect_err("a 21st UAV");
        assert!(
            why.contains("the run would have 21 UAVs, more than 20"),
            "{why}"
        );
        // Greedy caps its own sets: nothing is refused for the caps.
        for policy in ["greedy", "lazy", "none"] {
            assert!(check(policy, 40).is_ok(), "{policy}");
        }
    }

    #[test]
    fn joins_are_refused_in_order_duplicate_full_cost_patrol() {
        let grid = Problem::Grid(Box::new(grid()));
        let ok = join(7, PatrolWire::fixed(0).expect("a patrol"));
        assert!(admit(&ok, false, 0, 2, &grid).is_ok());
        let status = |r: Result<PatrolWire, (AnnounceStatus, String)>| r.err().map(|(s, _)| s);
        assert_eq!(
            status(admit(&ok, true, 9, 2, &grid)),
            Some(AnnounceStatus::DuplicateId)
        );
        assert_eq!(
            admit(&ok, false, 2, 2, &grid).err(),
            Some((
                AnnounceStatus::SwarmFull,
                "the swarm is full (2 UAVs)".to_string()
            ))
        );
        let mut free = ok;
        free.cost = 0.0;
        assert_eq!(
            status(admit(&free, false, 0, 2, &grid)),
            Some(AnnounceStatus::BadSensor)
        );
        let lost = join(7, PatrolWire::fixed(64).expect("a patrol"));
        assert_eq!(
            status(admit(&lost, false, 0, 2, &grid)),
            Some(AnnounceStatus::BadPatrol)
        );
    }

    fn tiger_posts() -> Problem {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let spec = shared::problem::ProblemSpec::File {
            pomdp: root.join("models/tiger.pomdp"),
            sources: root.join("models/tiger-posts.toml"),
        };
        spec.load().expect("the Tiger posts")
    }

    #[test]
    fn a_model_files_run_admits_only_its_declared_sources() {
        let problem = tiger_posts();
        let file = problem.file().expect("a model file");
        let near = &file.sources().sources[0];
        let mut ok = join(near.id, PatrolWire::fixed(0).expect("a patrol"));
        ok.source = 1;
        ok.fingerprint = file.fingerprint();
        ok.cost = near.cost;
        assert!(admit(&ok, false, 0, 2, &problem).is_ok());
        let refused = |a: &Announce| {
            let (status, why) = admit(a, false, 0, 2, &problem).expect_err("refused");
            assert_eq!(status, AnnounceStatus::WrongSource, "{why}");
            why
        };
        let mut foreign = ok;
        foreign.fingerprint ^= 1;
        assert!(refused(&foreign).contains("another model or sources file"));
        let mut unknown = ok;
        unknown.source = 9;
        assert!(refused(&unknown).contains("one of its 2 declared sources"));
        let mut grid_uav = ok;
        grid_uav.source = GRID_SENSOR;
        assert!(refused(&grid_uav).contains("declared sources"));
        let mut other_id = ok;
        other_id.uav_id = near.id + 10;
        assert!(refused(&other_id).contains("announced as id"));
        // And a declared source in a grid's run.
        let grid = Problem::Grid(Box::new(grid()));
        let (status, _) = admit(&ok, false, 0, 2, &grid).expect_err("refused");
        assert_eq!(status, AnnounceStatus::WrongSource);
    }
}
