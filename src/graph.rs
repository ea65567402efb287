//! The communication graph (section 2.1): adjacency, Laplacian `L`, leader matrix `D`, and
//! Lemma 1 (`L + D` positive definite iff connected with at least one leader link).

use nalgebra::{DMatrix, SymmetricEigen};

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GraphError {
    #[error("the swarm has no UAVs")]
    NoUavs,
    #[error("edge [{a}, {b}]: UAV id out of range 1..={n}")]
    EdgeIdOutOfRange { a: usize, b: usize, n: usize },
    #[error("edge [{a}, {a}] is a self-loop")]
    SelfLoop { a: usize },
    #[error("edge [{a}, {b}] is listed twice")]
    DuplicateEdge { a: usize, b: usize },
    #[error("leader link to UAV {id}: id out of range 1..={n}")]
    LeaderIdOutOfRange { id: usize, n: usize },
    #[error("UAV {id} is listed twice as seeing the leader")]
    DuplicateLeader { id: usize },
    #[error("no UAV sees the leader (all d_i = 0): Lemma 1 needs at least one d_i > 0")]
    NoLeaderLink,
    #[error(
        "UAVs {ids:?} cannot be reached from any UAV that sees the leader: Lemma 1 needs the graph connected"
    )]
    Unreachable { ids: Vec<usize> },
}

/// An undirected communication graph over UAVs `1..=N` (stored 0-based) with leader links.
#[derive(Debug, Clone, PartialEq)]
pub struct CommGraph {
    /// Sorted neighbour lists (0-based); the sort fixes the summation order for determinism.
    neighbours: Vec<Vec<usize>>,
    /// `d_i` in {0, 1}.
    leader: Vec<f64>,
    /// Whether the ground station (the leader's process) sends each vehicle the traffic it
    /// senses (`remedies.safety_filter`): a `traffic/i` link to every agent.
    traffic: bool,
}

impl CommGraph {
    /// Builds the graph from 1-based edges and leader ids and checks Lemma 1's preconditions.
    pub fn new(n: usize, edges: &[[usize; 2]], leader: &[usize]) -> Result<Self, GraphError> {
        if n == 0 {
            return Err(GraphError::NoUavs);
        }
        let mut neighbours = vec![Vec::new(); n];
        for &[a, b] in edges {
            if a == 0 || b == 0 || a > n || b > n {
                return Err(GraphError::EdgeIdOutOfRange { a, b, n });
            }
            if a == b {
                return Err(GraphError::SelfLoop { a });
            }
            if neighbours[a - 1].contains(&(b - 1)) {
                return Err(GraphError::DuplicateEdge { a, b });
            }
            neighbours[a - 1].push(b - 1);
            neighbours[b - 1].push(a - 1);
        }
        neighbours.iter_mut().for_each(|l| l.sort_unstable());
        let mut d = vec![0.0; n];
        for &id in leader {
            if id == 0 || id > n {
                return Err(GraphError::LeaderIdOutOfRange { id, n });
            }
            if d[id - 1] > 0.0 {
                return Err(GraphError::DuplicateLeader { id });
            }
            d[id - 1] = 1.0;
        }
        if leader.is_empty() {
            return Err(GraphError::NoLeaderLink);
        }
        let graph = Self {
            neighbours,
            leader: d,
            traffic: false,
        };
        let unreachable = graph.unreachable_from_leader();
        if !unreachable.is_empty() {
            return Err(GraphError::Unreachable {
                ids: unreachable.iter().map(|i| i + 1).collect(),
            });
        }
        Ok(graph)
    }

    pub fn len(&self) -> usize {
        self.neighbours.len()
    }

    /// The same graph with the traffic links on or off.
    pub fn with_traffic(mut self, on: bool) -> Self {
        self.traffic = on;
        self
    }

    /// Whether every agent hears the traffic it senses (`traffic/i`) from the leader's
    /// process.
    pub fn has_traffic(&self) -> bool {
        self.traffic
    }

    pub fn is_empty(&self) -> bool {
        self.neighbours.is_empty()
    }

    /// Neighbours of UAV `i` (0-based), sorted.
    pub fn neighbours(&self, i: usize) -> &[usize] {
        &self.neighbours[i]
    }

    /// Number of undirected edges.
    pub fn edge_count(&self) -> usize {
        self.neighbours.iter().map(Vec::len).sum::<usize>() / 2
    }

    /// `d_i` (0-based `i`).
    pub fn leader_gain(&self, i: usize) -> f64 {
        self.leader[i]
    }

    pub fn sees_leader(&self, i: usize) -> bool {
        self.leader[i] > 0.0
    }

    /// Laplacian `L` (section 2.1).
    pub fn laplacian(&self) -> DMatrix<f64> {
        let n = self.len();
        let mut l = DMatrix::zeros(n, n);
        for (i, nb) in self.neighbours.iter().enumerate() {
            l[(i, i)] = nb.len() as f64;
            for &j in nb {
                l[(i, j)] = -1.0;
            }
        }
        l
    }

    /// `D = diag(d_1..d_N)`.
    pub fn leader_matrix(&self) -> DMatrix<f64> {
        DMatrix::from_diagonal(&nalgebra::DVector::from_vec(self.leader.clone()))
    }

    /// Eigenvalues of `L + D`, ascending. Lemma 1: all positive for a valid graph.
    pub fn lemma1_eigenvalues(&self) -> Vec<f64> {
        let m = self.laplacian() + self.leader_matrix();
        let mut ev: Vec<f64> = SymmetricEigen::new(m).eigenvalues.iter().copied().collect();
        ev.sort_by(f64::total_cmp);
        ev
    }

    /// Smallest eigenvalue of `L + D`: how fast a common-mode error decays through `chi`.
    pub fn lemma1_min_eigenvalue(&self) -> f64 {
        self.lemma1_eigenvalues()[0]
    }

    /// The consensus delay bound of Olfati-Saber and Murray (2004, Theorem 10): first-order
    /// consensus `x' = -L x(t - tau)` with one delay `tau` on every edge stays stable for
    /// `tau < pi / (2 lambda_max(L))`, in seconds of the law's time. Infinite without edges.
    pub fn consensus_delay_bound(&self) -> f64 {
        let ev = SymmetricEigen::new(self.laplacian()).eigenvalues;
        let lambda_max = ev.iter().copied().fold(0.0, f64::max);
        if lambda_max > 0.0 {
            std::f64::consts::FRAC_PI_2 / lambda_max
        } else {
            f64::INFINITY
        }
    }

    /// Per UAV (0-based), the fewest edges to a UAV that sees the leader (0 for those that do):
    /// how many relays the leader's information needs, which bounds how fast it spreads.
    /// A valid graph has every UAV reachable, so every entry is finite.
    pub fn hops_from_leader(&self) -> Vec<usize> {
        let mut hops = vec![usize::MAX; self.len()];
        let mut queue = std::collections::VecDeque::new();
        for i in (0..self.len()).filter(|&i| self.sees_leader(i)) {
            hops[i] = 0;
            queue.push_back(i);
        }
        while let Some(i) = queue.pop_front() {
            for &j in &self.neighbours[i] {
                if hops[j] == usize::MAX {
                    hops[j] = hops[i] + 1;
                    queue.push_back(j);
                }
            }
        }
        hops
    }

    /// The largest of [`Self::hops_from_leader`]: the graph's depth seen from the leader.
    pub fn max_hops_from_leader(&self) -> usize {
        self.hops_from_leader().into_iter().max().unwrap_or(0)
    }

    /// UAVs (0-based) with no path to a UAV that sees the leader.
    fn unreachable_from_leader(&self) -> Vec<usize> {
        let n = self.len();
        let mut seen = self.leader.iter().map(|&d| d > 0.0).collect::<Vec<_>>();
        let mut stack: Vec<usize> = (0..n).filter(|&i| seen[i]).collect();
        while let Some(i) = stack.pop() {
            for &j in &self.neighbours[i] {
                if !seen[j] {
                    seen[j] = true;
                    stack.push(j);
                }
            }
        }
        (0..n).filter(|&i| !seen[i]).collect()
    }
}
