//! Planning problems: the ego's exact initial state and the goal states (time interval, and
//! optionally a position area or lanelets, an orientation and a velocity interval).

use roxmltree::Node;

use super::obstacles::SHAPE_NAMES;
use super::{Reader, RefKind};
use crate::error::Result;
use crate::model::{GoalPosition, GoalState, InitialState, PlanningProblem};
use crate::xml::{child, children, elements};

impl<'a, 'input> Reader<'a, 'input> {
    pub(super) fn read_planning_problem(&mut self, node: Node<'_, 'input>) -> Result<PlanningProblem> {
        let id = self.doc.id_attribute(node, "id")?;
        let initial_state = self.read_initial_state(self.doc.require(node, "initialState")?)?;
        let goal_states =
            children(node, "goalState").map(|goal| self.read_goal_state(goal)).collect::<Result<Vec<_>>>()?;
        if goal_states.is_empty() {
            return Err(self.doc.missing(node, "element <goalState> (a planning problem needs at least one)"));
        }
        Ok(PlanningProblem { id, initial_state, goal_states, source_line: self.doc.line(node) })
    }

    /// The ego's initial state. The XSD requires `yawRate` and `slipAngle`; when a file leaves
    /// them out they are 0, as commonroad-io fills them.
    fn read_initial_state(&self, node: Node<'_, 'input>) -> Result<InitialState> {
        let state = self.read_state(node)?;
        let velocity_mps = state.velocity_mps.ok_or_else(|| self.doc.missing(node, "element <velocity>"))?;
        Ok(InitialState {
            time_step: state.time_step,
            position_m: state.position_m,
            orientation_rad: state.orientation_rad,
            velocity_mps,
            yaw_rate_radps: state.yaw_rate_radps.unwrap_or(0.0),
            slip_angle_rad: state.slip_angle_rad.unwrap_or(0.0),
            acceleration_mps2: state.acceleration_mps2,
        })
    }

    fn read_goal_state(&mut self, node: Node<'_, 'input>) -> Result<GoalState> {
        let doc = &self.doc;
        let time_step = doc.time_interval(doc.require(node, "time")?)?;
        let orientation_rad = child(node, "orientation").map(|o| doc.interval(o)).transpose()?;
        let velocity_mps = child(node, "velocity").map(|v| doc.interval(v)).transpose()?;
        let position = child(node, "position").map(|p| self.read_goal_position(p)).transpose()?;
        Ok(GoalState { time_step, position, orientation_rad, velocity_mps })
    }

    fn read_goal_position(&mut self, node: Node<'_, 'input>) -> Result<GoalPosition> {
        let has_lanelets = child(node, "lanelet").is_some();
        let has_shapes = elements(node).any(|element| SHAPE_NAMES.contains(&element.tag_name().name()));
        match (has_lanelets, has_shapes) {
            (true, false) => Ok(GoalPosition::Lanelets(self.references(node, "lanelet", RefKind::Lanelet)?)),
            (false, true) => Ok(GoalPosition::Shapes(self.read_shapes(node)?)),
            (true, true) => Err(self.doc.unsupported(node, "a goal position mixing lanelets and shapes")),
            (false, false) if child(node, "point").is_some() => {
                Err(self.doc.invalid(node, "a goal position must be an area (shapes or lanelets), not a point"))
            }
            (false, false) => Err(self.doc.missing(node, "a rectangle, circle, polygon or lanelet")),
        }
    }
}
