"""Planners' schedules into IFC through ifc4d: MS Project XML, P6 XML, P6 XER; format by content; the link CSV."""

import csv
import datetime
import io
import shutil
import sqlite3

import hypothesis.strategies as st
import ifcopenshell
import ifcopenshell.api.project
import ifcopenshell.api.root
import pytest
from hypothesis import HealthCheck, given, settings

from workface.cli import main
from workface.errors import WorkfaceError
from workface.ifc_tools.schedule_import import import_schedule, read_schedule, schedule_format, source_task_schedule

MSP_NAMESPACE = "http://schemas.microsoft.com/project"
P6_NAMESPACE = "http://xmlns.oracle.com/Primavera/P6/V8.3/API/BusinessObjects"


def msp_xml(tasks, calendars=""):
    return (f'<?xml version="1.0"?><Project xmlns="{MSP_NAMESPACE}"><Name>Site</Name>{calendars}'
            f"<Tasks>{tasks}</Tasks></Project>")


def msp_task(uid, name, start="2024-01-08T08:00:00", finish="2024-01-08T17:00:00", links=""):
    return (f"<Task><UID>{uid}</UID><Name>{name}</Name><OutlineLevel>1</OutlineLevel><Start>{start}</Start>"
            f"<Finish>{finish}</Finish><Duration>PT8H0M0S</Duration>{links}</Task>")


def msp_link(predecessor, link_type=1, lag=0, lag_format=7):
    return (f"<PredecessorLink><PredecessorUID>{predecessor}</PredecessorUID><Type>{link_type}</Type>"
            f"<LinkLag>{lag}</LinkLag><LagFormat>{lag_format}</LagFormat></PredecessorLink>")


# A P6 XML export as P6 writes it (APIBusinessObjects > Calendar, Project > WBS, Activity, Relationship):
# a WBS node "Walls" with three activities after a root "Footing" activity, one link of each type, one with lag.
P6_XML = f"""<?xml version="1.0" encoding="UTF-8"?>
<APIBusinessObjects xmlns="{P6_NAMESPACE}">
  <Calendar>
    <ObjectId>1</ObjectId><Name>Standard 5 day</Name><Type>Global</Type><HoursPerDay>8</HoursPerDay>
    <StandardWorkWeek>
      <StandardWorkHours><DayOfWeek>Sunday</DayOfWeek><WorkTime/></StandardWorkHours>
      {"".join(f"<StandardWorkHours><DayOfWeek>{day}</DayOfWeek><WorkTime><Start>08:00:00</Start>"
               "<Finish>16:00:00</Finish></WorkTime></StandardWorkHours>"
               for day in ("Monday", "Tuesday", "Wednesday", "Thursday", "Friday"))}
      <StandardWorkHours><DayOfWeek>Saturday</DayOfWeek><WorkTime/></StandardWorkHours>
    </StandardWorkWeek>
  </Calendar>
  <Project>
    <ObjectId>100</ObjectId><Id>WF</Id><Name>Masonry house</Name>
    <ActivityDefaultCalendarObjectId>1</ActivityDefaultCalendarObjectId>
    <WBS><ObjectId>10</ObjectId><Code>W</Code><Name>Walls</Name><ParentObjectId></ParentObjectId><SequenceNumber>1</SequenceNumber></WBS>
    {"".join(f'''<Activity><ObjectId>{oid}</ObjectId><Id>{aid}</Id><Name>{name}</Name><Type>Task Dependent</Type>
      <Status>{status}</Status><WBSObjectId>{wbs}</WBSObjectId><CalendarObjectId>1</CalendarObjectId>
      <StartDate>{start}T08:00:00</StartDate><FinishDate>{start}T16:00:00</FinishDate><PlannedDuration>8</PlannedDuration>
      <ActualStartDate>{actual}</ActualStartDate><PercentComplete>{percent}</PercentComplete></Activity>'''
             for oid, aid, name, status, wbs, start, actual, percent in (
                 (1, "A1000", "Footing", "Completed", "", "2024-01-08", "2024-01-08T08:00:00", 1),
                 (2, "A1010", "Ground course", "In Progress", 10, "2024-01-09", "2024-01-09T08:00:00", 0.5),
                 (3, "A1020", "Second course", "Not Started", 10, "2024-01-10", "", 0),
                 (4, "A1030", "Pointing", "Not Started", 10, "2024-01-10", "", 0)))}
    {"".join(f'''<Relationship><ObjectId>{oid}</ObjectId><PredecessorActivityObjectId>{p}</PredecessorActivityObjectId>
      <SuccessorActivityObjectId>{s}</SuccessorActivityObjectId><Type>{kind}</Type><Lag>{lag}</Lag></Relationship>'''
             for oid, p, s, kind, lag in ((1, 1, 2, "Finish to Start", 0), (2, 2, 3, "Start to Start", 8),
                                          (3, 3, 4, "Finish to Finish", 0), (4, 1, 4, "Start to Finish", 0)))}
  </Project>
</APIBusinessObjects>
"""


def xer(*tables):
    """An XER file: the ERMHDR line, then each (name, fields, rows) as %T, %F and %R lines, then %E."""
    lines = ["ERMHDR\t19.12\t2024-01-05\tProject\tADMIN\tadmin\tdbxDatabaseNoName\tProject Management\tUSD"]
    for name, fields, rows in tables:
        lines += [f"%T\t{name}", "%F\t" + "\t".join(fields)] + ["%R\t" + "\t".join(map(str, row)) for row in rows]
    return "\r\n".join(lines + ["%E"]) + "\r\n"


CALENDAR_DATA = ("(0||CalendarData()(  (0||DaysOfWeek()(    (0||1()())"
                 + "".join(f"    (0||{day}()(      (0||0(s|08:00|f|12:00)())      (0||1(s|13:00|f|17:00)())))"
                           for day in range(2, 7))
                 + "    (0||7()())))  (0||VIEW(ShowTotal|Y)())  (0||Exceptions()())))")
PROJECT = ("PROJECT", ["proj_id", "proj_short_name"], [[1, "WF-HOUSE"]])
CALENDAR = ("CALENDAR", ["clndr_id", "clndr_name", "day_hr_cnt", "clndr_type", "clndr_data"],
            [[7, "Standard 5 day", 8, "CA_Base", CALENDAR_DATA]])
PROJWBS = ("PROJWBS", ["wbs_id", "proj_id", "parent_wbs_id", "wbs_short_name", "wbs_name", "seq_num", "proj_node_flag"],
           [[20, 1, "", "WF-HOUSE", "WF-HOUSE", 0, "Y"], [21, 1, 20, "W", "Walls", 1, "N"]])
TASK_FIELDS = ["task_id", "proj_id", "wbs_id", "clndr_id", "task_code", "task_name", "task_type", "status_code",
               "act_start_date", "act_end_date", "target_start_date", "target_end_date", "target_drtn_hr_cnt",
               "phys_complete_pct"]
TASKS = [[1, 1, 20, 7, "A1000", "Footing", "TT_Task", "TK_Complete", "2024-01-08 08:00", "2024-01-08 17:00",
          "2024-01-08 08:00", "2024-01-08 17:00", 8, 100],
         [2, 1, 21, 7, "A1010", "Ground course", "TT_Task", "TK_Active", "2024-01-09 08:00", "", "2024-01-09 08:00",
          "2024-01-09 17:00", 8, 50],
         [3, 1, 21, 7, "A1020", "Second course", "TT_Task", "TK_NotStart", "", "", "2024-01-10 08:00",
          "2024-01-10 17:00", 8, 0],
         [4, 1, 21, 7, "A1030", "Walls done", "TT_FinMile", "TK_NotStart", "", "", "2024-01-10 17:00",
          "2024-01-10 17:00", 0, 0]]
PRED_FIELDS = ["task_pred_id", "task_id", "pred_task_id", "proj_id", "pred_proj_id", "pred_type", "lag_hr_cnt"]
PREDS = [[1, 2, 1, 1, 1, "PR_FS", 0], [2, 3, 2, 1, 1, "PR_SS", 4], [3, 4, 3, 1, 1, "PR_FF", 0],
         [4, 4, 1, 1, 1, "PR_SF", 0]]


def xer_file(path, tasks=TASKS, preds=PREDS):
    path.write_text(xer(PROJECT, CALENDAR, PROJWBS, ("TASK", TASK_FIELDS, tasks), ("TASKPRED", PRED_FIELDS, preds)))
    return path


def links_by_name(schedule):
    names = {task.key: task.name for task in schedule.tasks}
    return {(names[link.predecessor], names[link.successor]): (link.sequence_type, link.lag) for link in schedule.links}


def test_the_format_is_told_by_the_content_not_the_name(tmp_path):
    (tmp_path / "project.txt").write_text(msp_xml(msp_task(1, "Footing")))
    (tmp_path / "export.xml").write_text(xer(PROJECT))
    (tmp_path / "p6.dat").write_text(P6_XML)
    sqlite3.connect(tmp_path / "plan.xml").execute("create table BAR (ID integer)").connection.close()
    assert schedule_format(tmp_path / "project.txt") == "msp"
    assert schedule_format(tmp_path / "export.xml") == "xer"
    assert schedule_format(tmp_path / "p6.dat") == "p6xml"
    assert schedule_format(tmp_path / "plan.xml") == "powerproject"
    (tmp_path / "other.xml").write_text("<html><body/></html>")
    with pytest.raises(WorkfaceError, match=r"not an MS Project XML or .* schedule \(its XML root is 'html'\)"):
        schedule_format(tmp_path / "other.xml")
    with pytest.raises(WorkfaceError, match=r"not an MS Project XML schedule \(it is Primavera P6 XER\)"):
        read_schedule(tmp_path / "export.xml", formats=("msp",))


def test_schependomlaan_comes_through_ifc4d_with_every_task_and_link(data_dir):
    imported = import_schedule(data_dir / "schedules" / "schependomlaan-msproject.xml")
    model = imported.model
    assert imported.work_schedule.Name == "Schependomlaan Nijmegen"
    assert len(model.by_type("IfcTask")) == 157 and len(imported.tasks) == 157
    sequences = model.by_type("IfcRelSequence")
    assert len(sequences) == 48
    start_to_start = [rel for rel in sequences if rel.SequenceType == "START_START"]
    assert len(start_to_start) == 4
    # The one lag, 4800 tenths of a minute, is one 8-hour working day.
    assert [rel.TimeLag.LagValue.wrappedValue for rel in sequences if rel.TimeLag] == ["P1D"]
    assert all(task.TaskTime.ScheduleStart for task in model.by_type("IfcTask"))
    calendars = {calendar.Identification: calendar.Name for calendar in model.by_type("IfcWorkCalendar")}
    assert len(calendars) == 4 and calendars["1"] == "Prognosekalender verlof / rv / vv"


def test_a_percentage_lag_stays_a_ratio_and_an_elapsed_lag_elapsed_time(tmp_path):
    # ifc4d drops LagFormat 19 (%) to no lag and counts LagFormat 8 (elapsed days) in working days.
    path = tmp_path / "lags.xml"
    path.write_text(msp_xml(msp_task(1, "Footing") + msp_task(2, "Walls", links=msp_link(1, 1, 50, 19))
                            + msp_task(3, "Cure", links=msp_link(1, 1, 14400, 8))))
    lags = {rel.RelatedProcess.Name: rel.TimeLag for rel in import_schedule(path).model.by_type("IfcRelSequence")}
    assert lags["Walls"].LagValue.is_a("IfcRatioMeasure") and lags["Walls"].LagValue.wrappedValue == 0.5
    assert (lags["Cure"].LagValue.wrappedValue, lags["Cure"].DurationType) == ("P1D", "ELAPSEDTIME")
    assert links_by_name(read_schedule(path))[("Footing", "Walls")] == ("FINISH_START", 0.5)


def test_a_file_without_calendars_gets_ms_projects_standard_calendar(tmp_path):
    path = tmp_path / "bare.xml"
    path.write_text(msp_xml(msp_task(1, "Footing")))
    model = import_schedule(path).model
    assert [calendar.Name for calendar in model.by_type("IfcWorkCalendar")] == ["Standard"]
    assert model.by_type("IfcTask")[0].TaskTime.ScheduleStart == "2024-01-08T08:00:00"


def test_p6_xml_keeps_the_wbs_every_link_type_lags_and_progress(tmp_path):
    path = tmp_path / "house.xml"
    path.write_text(P6_XML)
    imported = import_schedule(path)
    schedule = source_task_schedule(imported)
    parents = {task.name: task.parent for task in schedule.tasks}
    walls = next(task.key for task in schedule.tasks if task.name == "Walls")
    assert parents == {"Walls": None, "Ground course": walls, "Second course": walls, "Pointing": walls,
                       "Footing": None}
    assert links_by_name(schedule) == {
        ("Footing", "Ground course"): ("FINISH_START", datetime.timedelta()),
        ("Ground course", "Second course"): ("START_START", datetime.timedelta(days=1)),
        ("Second course", "Pointing"): ("FINISH_FINISH", datetime.timedelta()),
        ("Footing", "Pointing"): ("START_FINISH", datetime.timedelta()),
    }
    times = {task.Name: task.TaskTime for task in imported.model.by_type("IfcTask") if task.TaskTime}
    assert times["Ground course"].ActualStart == "2024-01-09T08:00:00"
    assert times["Ground course"].Completion == 0.5
    assert sorted(imported.tasks) == ["A1000", "A1010", "A1020", "A1030"]


def test_xer_keeps_the_wbs_every_link_type_the_working_week_and_progress(tmp_path):
    imported = import_schedule(xer_file(tmp_path / "house.xer"))
    schedule = source_task_schedule(imported)
    assert imported.work_schedule.Name == "WF-HOUSE"
    walls = next(task.key for task in schedule.tasks if task.name == "Walls")
    assert {task.name: task.parent for task in schedule.tasks} == {
        "Walls": None, "Ground course": walls, "Second course": walls, "Walls done": walls, "Footing": None}
    # lag_hr_cnt 4 on the 8-hour calendar: half a working day.
    assert links_by_name(schedule) == {
        ("Footing", "Ground course"): ("FINISH_START", datetime.timedelta()),
        ("Ground course", "Second course"): ("START_START", datetime.timedelta(hours=12)),
        ("Second course", "Walls done"): ("FINISH_FINISH", datetime.timedelta()),
        ("Footing", "Walls done"): ("START_FINISH", datetime.timedelta()),
    }
    tasks = {task.Name: task for task in imported.model.by_type("IfcTask")}
    assert tasks["Footing"].TaskTime.ActualFinish == "2024-01-08T17:00:00"
    assert tasks["Ground course"].TaskTime.Completion == 0.5 and tasks["Ground course"].Status == "In Progress"
    assert tasks["Walls done"].IsMilestone and tasks["Footing"].Identification == "A1000"
    (calendar,) = imported.model.by_type("IfcWorkCalendar")
    weekdays = sorted(day for time in calendar.WorkingTimes for day in time.RecurrencePattern.WeekdayComponent)
    assert weekdays == [1, 2, 3, 4, 5]
    periods = calendar.WorkingTimes[0].RecurrencePattern.TimePeriods
    assert [(period.StartTime, period.EndTime) for period in periods] == [("08:00:00", "12:00:00"),
                                                                          ("13:00:00", "17:00:00")]


@pytest.mark.parametrize(
    ("tasks", "preds", "message"),
    [
        (TASKS + [TASKS[0]], PREDS, "task_id 1 appears twice"),
        (TASKS, PREDS + [[5, 2, 2, 1, 1, "PR_FS", 0]], "task 2 is its own predecessor"),
        (TASKS, PREDS + [[5, 2, 99, 1, 1, "PR_FS", 0]], "links task_id '99', which the TASK table does not have"),
        (TASKS, PREDS + [[5, 3, 1, 1, 1, "PR_XX", 0]], "link type 'PR_XX' is none of"),
        (TASKS, PREDS + [[5, 3, 1, 1, 1, "PR_FS", "soon"]], "lag_hr_cnt 'soon' is not a number"),
        ([TASKS[2][:10] + ["next week"] + TASKS[2][11:]], [], "target_start_date 'next week' is not a date"),
    ],
)
def test_xer_mistakes_are_errors_naming_the_row(tmp_path, tasks, preds, message):
    with pytest.raises(WorkfaceError, match=message):
        import_schedule(xer_file(tmp_path / "bad.xer", tasks, preds))


def test_an_sqlite_file_that_is_no_powerproject_file_is_one_error(tmp_path):
    path = tmp_path / "notes.pp"
    sqlite3.connect(path).execute("create table NOTES (text)").connection.close()
    with pytest.raises(WorkfaceError, match="an SQLite database but not a Powerproject file"):
        import_schedule(path)


@pytest.fixture
def scheduling_model(tmp_path, data_dir):
    return shutil.copy(data_dir / "construction-scheduling-task_IFC4.ifc", tmp_path / "model.ifc")


def test_import_schedule_links_elements_so_that_the_plan_reads_the_model(scheduling_model, tmp_path, capsys):
    model = ifcopenshell.open(scheduling_model)
    slab, *walls = sorted(model.by_type("IfcSlab") + model.by_type("IfcWall"), key=lambda e: (e.is_a() != "IfcSlab",
                                                                                              e.Name))
    schedule = tmp_path / "site.xml"
    schedule.write_text(msp_xml(msp_task(7, "Walls", "2024-01-01T08:00:00", links=msp_link(3))
                                + msp_task(3, "Slab", "2024-02-01T08:00:00")))
    links = tmp_path / "links.csv"
    links.write_text("GlobalId,TaskName\n" + "".join(f"{e.GlobalId},{'Slab' if e == slab else 'Walls'}\n"
                                                     for e in [slab, *walls]))
    out = tmp_path / "scheduled.ifc"
    assert main(["plan", "import-schedule", str(schedule), "--model", str(scheduling_model), "--link", str(links),
                 "-o", str(out)]) == 0
    err = capsys.readouterr().err
    assert "MS Project XML: work schedule 'Site', 2 tasks, 1 links" in err
    assert "5 elements are outputs of 2 tasks" in err
    assert main(["plan", "derive", str(out), "--from", "schedule", "--schedule", "Site"]) == 0
    steps = {row["Name"]: int(row["Step"]) for row in csv.DictReader(io.StringIO(capsys.readouterr().out))}
    assert steps == {"Slab #1": 1, "Wall #1": 2, "Wall #2": 2, "Wall #3": 2, "Wall #4": 2}


def test_importing_again_replaces_the_schedule_of_the_same_name(scheduling_model, tmp_path, capsys):
    schedule = tmp_path / "site.xml"
    schedule.write_text(msp_xml(msp_task(1, "Slab")))
    out = tmp_path / "out.ifc"
    arguments = ["plan", "import-schedule", str(schedule), "--model", str(scheduling_model), "-o", str(out)]
    assert main(arguments) == 0
    assert main([*arguments[:4], str(out), "-o", str(out)]) == 0
    assert "replaced the model's earlier work schedule 'Site'" in capsys.readouterr().err
    assert [s.Name for s in ifcopenshell.open(out).by_type("IfcWorkSchedule")].count("Site") == 1


def test_an_ifc2x3_model_is_refused_and_not_written(data_dir, tmp_path, capsys):
    schedule = tmp_path / "site.xml"
    schedule.write_text(msp_xml(msp_task(1, "Slab")))
    out = tmp_path / "out.ifc"
    assert main(["plan", "import-schedule", str(schedule), "--model",
                 str(data_dir / "schependomlaan-YTONG-Kavel-01.ifc"), "-o", str(out)]) == 2
    assert "needs an IFC4 or IFC4X3 model; this one is IFC2X3" in capsys.readouterr().err
    assert not out.exists()


def test_a_link_to_an_element_the_model_lacks_is_one_error_line(scheduling_model, tmp_path, capsys):
    schedule = tmp_path / "site.xml"
    schedule.write_text(msp_xml(msp_task(1, "Slab")))
    links = tmp_path / "links.csv"
    links.write_text("GlobalId,TaskID\n3Xq0elsewhere000000000,1\n")
    out = tmp_path / "out.ifc"
    assert main(["plan", "import-schedule", str(schedule), "--model", str(scheduling_model), "--link", str(links),
                 "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("workface: error: ") and "links.csv:2: 3Xq0elsewhere000000000 is not an element" in err
    assert not out.exists()


def _text(alphabet="0123456789-:T .<>&x%"):
    return st.text(alphabet=alphabet, max_size=12)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(uids=st.lists(_text("0123 x"), min_size=1, max_size=4), levels=st.lists(_text("0123 x-"), max_size=4),
       dates=st.lists(_text(), max_size=4), lags=st.lists(_text("0123456789.-naex"), max_size=4),
       formats=st.lists(st.sampled_from(["7", "8", "19", "20", "", "x"]), max_size=4), raw=st.binary(max_size=40))
def test_any_ms_project_file_loads_or_is_a_workface_error(tmp_path, uids, levels, dates, lags, formats, raw):
    def pick(values, index, default=""):
        return values[index % len(values)] if values else default

    tasks = "".join(
        f"<Task><UID>{uid}</UID><Name>T{index}</Name><OutlineLevel>{pick(levels, index, '1')}</OutlineLevel>"
        f"<Start>{pick(dates, index)}</Start><PredecessorLink><PredecessorUID>{pick(uids, index + 1)}</PredecessorUID>"
        f"<Type>{index % 5}</Type><LinkLag>{pick(lags, index, '0')}</LinkLag><LagFormat>{pick(formats, index)}"
        "</LagFormat></PredecessorLink></Task>"
        for index, uid in enumerate(uids)
    )
    path = tmp_path / "random.xml"
    text = msp_xml(tasks).encode().replace(b"<Tasks>", b"<Tasks>" + raw if raw.startswith(b"<") else b"<Tasks>")
    path.write_bytes(text)
    try:
        read_schedule(path)
    except WorkfaceError:
        pass


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(cells=st.lists(st.text(alphabet="0123456789AP_FSTK -:x", max_size=10), min_size=4, max_size=30),
       drop=st.integers(min_value=0, max_value=40))
def test_any_xer_file_loads_or_is_a_workface_error(tmp_path, cells, drop):
    rows = [row[:] for row in TASKS]
    for index, cell in enumerate(cells):
        rows[index % len(rows)][index % len(TASK_FIELDS)] = cell
    text = xer(PROJECT, CALENDAR, PROJWBS, ("TASK", TASK_FIELDS, rows), ("TASKPRED", PRED_FIELDS, PREDS))
    path = tmp_path / "random.xer"
    path.write_text(text[: len(text) - drop])
    try:
        import_schedule(path)
    except WorkfaceError:
        pass


def test_an_empty_model_is_made_for_a_schedule_read_on_its_own(tmp_path):
    path = tmp_path / "site.xml"
    path.write_text(msp_xml(msp_task(1, "Slab")))
    model = import_schedule(path).model
    assert isinstance(model, ifcopenshell.file) and model.schema == "IFC4"
    assert len(model.by_type("IfcProject")) == 1


def test_a_model_given_keeps_its_own_project(tmp_path):
    model = ifcopenshell.api.project.create_file(version="IFC4")
    ifcopenshell.api.root.create_entity(model, ifc_class="IfcProject", name="Mine")
    path = tmp_path / "site.xml"
    path.write_text(msp_xml(msp_task(1, "Slab")))
    assert import_schedule(path, model).model is model
    assert [project.Name for project in model.by_type("IfcProject")] == ["Mine"]


def test_the_project_summary_task_is_left_out_and_a_file_without_namespace_is_read(tmp_path):
    # OutlineLevel 0 is MS Project's project summary; ifc4d would make it a summary task over the whole file.
    path = tmp_path / "plain.xml"
    path.write_text("<Project><Name>Site</Name><Tasks>"
                    "<Task><UID>0</UID><Name>Site</Name><OutlineLevel>0</OutlineLevel></Task>"
                    "<Task><UID>1</UID><Name>Footing</Name><Start>2024-01-08T08:00:00</Start></Task>"
                    "<Task><UID>2</UID><Name>Walls</Name><Start>2024-01-09T08:00:00</Start>"
                    "<PredecessorLink><PredecessorUID>0</PredecessorUID></PredecessorLink>"
                    "<PredecessorLink><PredecessorUID>1</PredecessorUID></PredecessorLink></Task></Tasks></Project>")
    schedule = read_schedule(path)
    assert [(task.key, task.name, task.parent) for task in schedule.tasks] == [("1", "Footing", None),
                                                                              ("2", "Walls", None)]
    assert links_by_name(schedule) == {("Footing", "Walls"): ("FINISH_START", datetime.timedelta())}
