"""MS Project XML schedules: tasks, outline nesting, predecessor links, and the element mapping CSV."""

import datetime

import pytest

from workface.errors import WorkfaceError
from workface.ifc_tools.msproject import read_task_mapping, with_products
from workface.ifc_tools.plan_from_schedule import plan_from_tasks
from workface.ifc_tools.schedule_import import read_schedule
from workface.ifc_tools.task_graph import derived_starts, leaf_task_graph, order_tasks

NAMESPACE = "http://schemas.microsoft.com/project"


def msp_task(uid, name, level=1, start=None, finish=None, links=()):
    """One MSPDI Task record; ``links`` are (predecessor UID, type, LinkLag[, LagFormat, default 7 = days])."""
    dates = f"<Start>{start}</Start><Finish>{finish or start}</Finish>" if start else ""
    predecessors = "".join(
        f"<PredecessorLink><PredecessorUID>{p}</PredecessorUID><Type>{t}</Type><LinkLag>{lag}</LinkLag>"
        f"<LagFormat>{fmt[0] if fmt else 7}</LagFormat></PredecessorLink>"
        for p, t, lag, *fmt in links
    )
    return (f"<Task><UID>{uid}</UID><ID>{uid}</ID><Name>{name}</Name><OutlineLevel>{level}</OutlineLevel>"
            f"{dates}{predecessors}</Task>")


def write_msp(path, *tasks):
    path.write_text(f'<?xml version="1.0"?><Project xmlns="{NAMESPACE}"><Name>t</Name>'
                    f'<Tasks>{"".join(tasks)}</Tasks></Project>')
    return path


def test_schependomlaan_order_respects_all_48_links(data_dir):
    schedule = read_schedule(data_dir / "schedules" / "schependomlaan-msproject.xml")
    assert len(schedule.tasks) == 157
    assert len(schedule.links) == 48

    ordered = order_tasks(leaf_task_graph(schedule))
    position = {task.key: index for index, task in enumerate(ordered)}
    assert len(ordered) == 157
    broken = [link for link in schedule.links if position[link.predecessor] >= position[link.successor]]
    assert broken == []


def test_schependomlaan_link_types_and_lag_are_read(data_dir):
    schedule = read_schedule(data_dir / "schedules" / "schependomlaan-msproject.xml")
    types = [link.sequence_type for link in schedule.links]
    assert types.count("FINISH_START") == 44
    assert types.count("START_START") == 4
    # One start-to-start link has LinkLag 4800 tenths of a minute: 8 working hours, one 8-hour working day.
    assert [link.lag for link in schedule.links if link.lag] == [datetime.timedelta(days=1)]


def test_outline_levels_nest_tasks_and_summary_links_reach_the_leaves(tmp_path):
    path = write_msp(
        tmp_path / "nested.xml",
        msp_task(1, "Roof", 1),
        msp_task(2, "Rafters", 2, "2024-01-01T08:00:00"),
        msp_task(3, "Tiles", 2, "2024-01-02T08:00:00"),
        msp_task(4, "Walls", 1, links=[(1, 1, 0)]),
        msp_task(5, "Ground floor", 2, "2023-12-01T08:00:00"),
        msp_task(6, "Upper floors", 2),
        msp_task(7, "First floor", 3, "2023-12-02T08:00:00"),
    )
    schedule = read_schedule(path)
    parents = {task.name: task.parent for task in schedule.tasks}
    assert parents == {"Roof": None, "Rafters": "1", "Tiles": "1", "Walls": None, "Ground floor": "4",
                       "Upper floors": "4", "First floor": "6"}
    # The walls are dated earlier, but the link says the whole roof comes first.
    names = [task.name for task in order_tasks(leaf_task_graph(schedule))]
    assert names == ["Rafters", "Tiles", "Ground floor", "First floor"]


def test_link_types_zero_to_three_map_to_ifc_sequence_types(tmp_path):
    path = write_msp(
        tmp_path / "types.xml",
        msp_task(1, "A", start="2024-01-01T08:00:00"),
        msp_task(2, "B", links=[(1, 0, 0), (1, 1, 0), (1, 2, 0), (1, 3, 600)]),
    )
    links = read_schedule(path).links
    assert [link.sequence_type for link in links] == ["FINISH_FINISH", "FINISH_START", "START_FINISH", "START_START"]
    # 600 tenths of a minute: one working hour, an eighth of the file's 8-hour working day.
    assert links[3].lag == datetime.timedelta(days=1) / 8


def test_percentage_lag_is_a_fraction_of_the_predecessor(tmp_path):
    # LagFormat 19 (%): LinkLag is the percentage itself; the forward pass scales the predecessor's duration.
    path = write_msp(
        tmp_path / "percent.xml",
        msp_task(1, "A", start="2024-01-01T08:00:00", finish="2024-01-05T08:00:00"),
        msp_task(2, "B", links=[(1, 1, 50, 19)]),
    )
    schedule = read_schedule(path)
    assert schedule.links[0].lag == 0.5
    starts = derived_starts(leaf_task_graph(schedule))
    assert starts["2"] - starts["1"] == datetime.timedelta(days=6)


def test_mapping_by_uid_and_by_name(tmp_path):
    schedule = read_schedule(
        write_msp(
            tmp_path / "s.xml",
            msp_task(1, "Footing", start="2024-01-01T08:00:00"),
            msp_task(2, "Masonry", start="2024-01-02T08:00:00"),
            msp_task(3, "Masonry", start="2024-01-03T08:00:00"),
        )
    )
    by_uid = tmp_path / "uid.csv"
    by_uid.write_text("GlobalId,TaskID\nF1,1\nW1,2\nW2,3\nX,99\n")
    mapping = read_task_mapping(by_uid, schedule)
    assert mapping.products == {"1": ["F1"], "2": ["W1"], "3": ["W2"]}
    assert mapping.unknown_tasks == ["99"]

    by_name = tmp_path / "name.csv"
    by_name.write_text("GUID;TaskName\nF1; footing \nW1;Masonry\n")
    mapping = read_task_mapping(by_name, schedule)
    assert mapping.products == {"1": ["F1"], "2": ["W1"], "3": ["W1"]}
    assert mapping.ambiguous_names == {"Masonry": ["2", "3"]}

    tasks = order_tasks(leaf_task_graph(with_products(schedule, mapping.products)))
    plan = plan_from_tasks(tasks, ["F1", "W1"])
    assert plan.steps == {"F1": 1, "W1": 2}
    assert [task.key for task in plan.tasks_without_new_elements] == ["3"]


def test_schependomlaan_event_log_maps_elements_by_task_name(data_dir):
    schedule = read_schedule(data_dir / "schedules" / "schependomlaan-msproject.xml")
    mapping = read_task_mapping(data_dir / "schedules" / "schependomlaan-eventlog-as-planned.csv", schedule)
    mapped_ids = {global_id for products in mapping.products.values() for global_id in products}
    assert len(mapped_ids) == 3505
    assert mapping.unknown_tasks == []


def test_mapping_without_a_task_column_is_rejected(tmp_path):
    schedule = read_schedule(write_msp(tmp_path / "s.xml", msp_task(1, "A")))
    path = tmp_path / "bad.csv"
    path.write_text("GlobalId,Colour\nX,red\n")
    with pytest.raises(WorkfaceError, match="task column"):
        read_task_mapping(path, schedule)


def test_not_an_msproject_file_is_a_clear_error(tmp_path):
    path = tmp_path / "other.xml"
    path.write_text("<root><child/></root>")
    with pytest.raises(WorkfaceError, match="not an MS Project XML"):
        read_schedule(path)
    path.write_text("not xml at all")
    with pytest.raises(WorkfaceError, match="not an MS Project XML"):
        read_schedule(path)


def msp_task_with(uid, name, **fields):
    """A Task record with raw ``fields`` (tag -> text), to write values MS Project would not."""
    extra = "".join(f"<{tag}>{text}</{tag}>" for tag, text in fields.items())
    return f"<Task><UID>{uid}</UID><Name>{name}</Name>{extra}</Task>"


@pytest.mark.parametrize(
    ("tasks", "message"),
    [
        # The second would silently replace the first.
        ([msp_task(1, "Footing"), msp_task(1, "Walls")], r"task UID 1 appears twice \(tasks 'Walls' and 'Footing'\)"),
        ([msp_task(1, "Footing"), msp_task(2, "Walls", links=[(2, 1, 0)])],
         r"task 'Walls' \(2\) is its own predecessor"),
        ([msp_task(1, "Footing"), msp_task(2, "Walls", links=[(9, 1, 0)])],
         r"task 'Walls' \(2\) follows task UID '9', which the file does not have"),
        ([msp_task_with(1, "Footing", OutlineLevel="x")], r"task 1: OutlineLevel 'x' is not a whole number"),
        ([msp_task(1, "Footing"), msp_task(2, "Walls", links=[(1, 1, "soon")])],
         r"task 'Walls' \(2\): LinkLag 'soon' is not a number"),
        ([msp_task(1, "Footing"), msp_task(2, "Walls", links=[(1, 1, "nan")])], r"LinkLag 'nan' is not a number"),
        ([msp_task_with(1, "Footing", Start="next week")], r"task 1: date 'next week' is not an ISO date-time"),
    ],
)
def test_schedule_mistakes_are_errors_naming_the_task(tmp_path, tasks, message):
    path = write_msp(tmp_path / "s.xml", *tasks)
    with pytest.raises(WorkfaceError, match=message):
        read_schedule(path)


def test_links_to_null_tasks_are_left_out_with_them(tmp_path):
    path = write_msp(tmp_path / "s.xml", msp_task(1, "Footing"), msp_task_with(2, "", IsNull="1"),
                     msp_task(3, "Walls", links=[(2, 1, 0), (1, 1, 0)]))
    schedule = read_schedule(path)
    assert [task.key for task in schedule.tasks] == ["1", "3"]
    assert [(link.predecessor, link.successor) for link in schedule.links] == [("1", "3")]


@pytest.fixture
def two_tasks(tmp_path):
    return read_schedule(write_msp(tmp_path / "s.xml", msp_task(1, "Footing"), msp_task(2, "Walls")))


def test_a_mapped_global_id_outside_the_model_is_an_error_with_its_line(tmp_path, two_tasks):
    path = tmp_path / "map.csv"
    path.write_text("GlobalId,TaskID\nF1,1\n\nW9,2\n")
    with pytest.raises(WorkfaceError, match=r"map.csv:4: W9 is not an element of the model"):
        read_task_mapping(path, two_tasks, element_ids={"F1", "W1"})
    assert read_task_mapping(path, two_tasks).products == {"1": ["F1"], "2": ["W9"]}


@pytest.mark.parametrize(("row", "missing"), [("F1,", "TaskID"), (",1", "GlobalId")])
def test_a_mapping_row_with_one_half_missing_is_an_error_with_its_line(tmp_path, two_tasks, row, missing):
    path = tmp_path / "map.csv"
    path.write_text(f"GlobalId,TaskID\nW1,2\n{row}\n")
    with pytest.raises(WorkfaceError, match=rf"map.csv:3: the row has no {missing}"):
        read_task_mapping(path, two_tasks)
