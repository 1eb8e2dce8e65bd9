// SPDX-License-Identifier: GPL-3.0-or-later

// Command goja-harness compiles a Flamenco job compiler script the way Flamenco Manager 3.x does
// and prints the job it authors, so that tests run the script in the Manager's engine (goja) and
// not in Node.
//
// What it reproduces of the Manager (internal/manager/job_compilers, read from its 3.3..3.9
// sources): the script is compiled with goja in strict mode; Go names are seen by the script with
// their first letter lower-cased (the Manager's UncapFieldNameMapper); the globals are `author`
// (Task, Command), `print`, `alert`, `path`, `process` and `formatTimestampLocal`; JOB_TYPE is
// exported into a typed job-type value; the job's settings are exactly what was submitted (no
// defaults, no `required`, no type checks); author.Command takes any name and parameters; and
// job.addTask stores a copy of the task, so commands or dependencies added to a task after
// job.addTask(task) are lost, as on the Manager.
//
// Where this goja (Debian's, from 2017) differs from the Managers' (2023): it runs ECMAScript 5.1
// only, so the job type is written in ES5.1; a Go function must get exactly its number of
// arguments; its ToValue has no float64 case, so the harness hands JSON numbers over as JS
// numbers; its ExportTo ignores the field mapping, so JOB_TYPE is exported through JSON; and the
// settings are a plain map[string]interface{} (the Manager's named JobSettings map behaves alike
// in the newer goja).
//
// usage: goja-harness SCRIPT.js SETTINGS.json
//
// Prints {"label", "settings", "tasks": [{"name", "type", "commands", "dependencies"}]} as JSON;
// exits 2 with a one-line message on stderr when the script does not compile, has no proper
// JOB_TYPE or compileJob, or compileJob throws.
package main

import (
	"encoding/json"
	"fmt"
	"os"
	"path"
	"reflect"
	"runtime"
	"strconv"
	"strings"
	"time"
	"unicode"
	"unicode/utf8"

	"github.com/dop251/goja"
)

// uncapMapper gives Go fields and methods to JavaScript with a lower-case first letter.
type uncapMapper struct{}

func uncap(name string) string {
	r, size := utf8.DecodeRuneInString(name)
	return string(unicode.ToLower(r)) + name[size:]
}

func (uncapMapper) FieldName(_ reflect.Type, f reflect.StructField) string { return uncap(f.Name) }
func (uncapMapper) MethodName(_ reflect.Type, m reflect.Method) string     { return uncap(m.Name) }

type authoredCommand struct {
	Name       string                 `json:"name"`
	Parameters map[string]interface{} `json:"parameters"`
}

type authoredTask struct {
	Name         string
	Type         string
	Commands     []authoredCommand
	Dependencies []*authoredTask
	id           int
}

type authoredJob struct {
	Name     string
	Created  time.Time
	Settings map[string]interface{}
	Metadata map[string]string
	Tasks    []authoredTask
}

// AddTask stores a copy, as the Manager does: later changes to the script's task are not seen.
func (j *authoredJob) AddTask(t *authoredTask) { j.Tasks = append(j.Tasks, *t) }

func (t *authoredTask) AddCommand(c *authoredCommand) { t.Commands = append(t.Commands, *c) }

func (t *authoredTask) AddDependency(dep *authoredTask) error {
	t.Dependencies = append(t.Dependencies, dep)
	return nil
}

type author struct{ nextID int }

func (a *author) Task(name, taskType string) (*authoredTask, error) {
	name, taskType = strings.TrimSpace(name), strings.TrimSpace(taskType)
	if name == "" {
		return nil, fmt.Errorf("author.Task(name, type): name is required")
	}
	if taskType == "" {
		return nil, fmt.Errorf("author.Task(name, type): type is required")
	}
	a.nextID++
	return &authoredTask{Name: name, Type: taskType, Commands: []authoredCommand{},
		Dependencies: []*authoredTask{}, id: a.nextID}, nil
}

// Command passes any command name and parameters through: only the Worker knows its commands.
func (a *author) Command(name string, parameters map[string]interface{}) (*authoredCommand, error) {
	return &authoredCommand{Name: name, Parameters: parameters}, nil
}

// jobSetting and jobType are the parts of the Manager's AvailableJobType the export checks.
type jobSetting struct {
	Key      string      `json:"key"`
	Type     string      `json:"type"`
	Subtype  string      `json:"subtype,omitempty"`
	Default  interface{} `json:"default,omitempty"`
	Eval     string      `json:"eval,omitempty"`
	Visible  string      `json:"visible,omitempty"`
	Required bool        `json:"required,omitempty"`
}

type jobType struct {
	Label       string       `json:"label"`
	Description string       `json:"description,omitempty"`
	Settings    []jobSetting `json:"settings"`
}

func fail(format string, args ...interface{}) {
	msg := strings.Replace(fmt.Sprintf(format, args...), "\n", " ", -1)
	fmt.Fprintf(os.Stderr, "goja-harness: %s\n", msg)
	os.Exit(2)
}

// describe formats a goja error; this goja's stack formatting can panic, the value cannot.
func describe(err error) (text string) {
	if ex, ok := err.(*goja.Exception); ok {
		defer func() {
			if recover() != nil {
				text = ex.Value().String()
			}
		}()
		return ex.Error()
	}
	return err.Error()
}

func newVM() (*goja.Runtime, *author) {
	vm := goja.New()
	vm.SetFieldNameMapper(uncapMapper{})
	printer := func(prefix string) func(goja.FunctionCall) goja.Value {
		return func(call goja.FunctionCall) goja.Value {
			parts := make([]string, len(call.Arguments))
			for i, a := range call.Arguments {
				parts[i] = a.String()
			}
			fmt.Fprintf(os.Stderr, "%s%s\n", prefix, strings.Join(parts, " "))
			return goja.Undefined()
		}
	}
	a := &author{}
	vm.Set("print", printer("print: "))
	vm.Set("alert", printer("alert: "))
	vm.Set("author", map[string]interface{}{"Task": a.Task, "Command": a.Command})
	vm.Set("path", map[string]interface{}{
		"basename": path.Base, "dirname": path.Dir, "join": path.Join,
		"stem": func(p string) string { b := path.Base(p); return strings.TrimSuffix(b, path.Ext(b)) },
	})
	vm.Set("process", map[string]interface{}{"platform": runtime.GOOS, "cwd": os.Getwd})
	vm.Set("formatTimestampLocal", func(t time.Time) string { return t.Local().Format("2006-01-02_150405") })
	return vm, a
}

func main() {
	if len(os.Args) != 3 {
		fail("usage: goja-harness SCRIPT.js SETTINGS.json")
	}
	scriptPath, settingsPath := os.Args[1], os.Args[2]
	src, err := os.ReadFile(scriptPath)
	if err != nil {
		fail("%s: %v", scriptPath, err)
	}
	program, err := goja.Compile(path.Base(scriptPath), string(src), true)
	if err != nil {
		fail("%s does not compile: %s", scriptPath, describe(err))
	}
	vm, _ := newVM()
	if _, err := vm.RunProgram(program); err != nil {
		fail("%s: %s", scriptPath, describe(err))
	}
	jtValue := vm.Get("JOB_TYPE")
	if jtValue == nil {
		fail("%s does not define a JOB_TYPE object", scriptPath)
	}
	// The Manager exports JOB_TYPE into its typed AvailableJobType; this goja's ExportTo does
	// not map field names, so the same typed export goes through JSON.
	var jt jobType
	jtJSON, err := json.Marshal(jtValue.Export())
	if err == nil {
		err = json.Unmarshal(jtJSON, &jt)
	}
	if err != nil || jt.Label == "" {
		fail("%s does not define a proper JOB_TYPE object (%v)", scriptPath, err)
	}
	compileJob, ok := goja.AssertFunction(vm.Get("compileJob"))
	if !ok {
		fail("%s does not define a compileJob(job) function", scriptPath)
	}

	raw, err := os.ReadFile(settingsPath)
	if err != nil {
		fail("%s: %v", settingsPath, err)
	}
	job := authoredJob{Name: "harness job", Created: time.Now(), Settings: map[string]interface{}{},
		Metadata: map[string]string{}}
	if err := json.Unmarshal(raw, &job.Settings); err != nil {
		fail("%s: not a JSON object of settings: %v", settingsPath, err)
	}
	// The Manager's goja turns a float64 setting (every JSON number) into a JS number; this
	// goja's ToValue has no float64 case and would wrap it in an object, so hand it the number.
	for key, v := range job.Settings {
		if f, isFloat := v.(float64); isFloat {
			number, err := vm.RunString(strconv.FormatFloat(f, 'g', -1, 64))
			if err != nil {
				fail("%s: setting '%s': %v", settingsPath, key, err)
			}
			job.Settings[key] = number
		}
	}
	if _, err := compileJob(nil, vm.ToValue(&job)); err != nil {
		fail("compileJob: %s", describe(err))
	}

	type taskOut struct {
		Name         string            `json:"name"`
		Type         string            `json:"type"`
		Commands     []authoredCommand `json:"commands"`
		Dependencies []string          `json:"dependencies"`
	}
	stored := map[int]bool{}
	for _, t := range job.Tasks {
		stored[t.id] = true
	}
	tasks := make([]taskOut, 0, len(job.Tasks))
	for _, t := range job.Tasks {
		deps := make([]string, 0, len(t.Dependencies))
		for _, d := range t.Dependencies {
			if !stored[d.id] {
				fail("compileJob: task '%s' depends on '%s', which is not in the job", t.Name, d.Name)
			}
			deps = append(deps, d.Name)
		}
		tasks = append(tasks, taskOut{t.Name, t.Type, t.Commands, deps})
	}
	settings := map[string]interface{}{}
	for key, v := range job.Settings {
		if value, isValue := v.(goja.Value); isValue {
			v = value.Export()
		}
		settings[key] = v
	}
	out, err := json.MarshalIndent(map[string]interface{}{
		"label": jt.Label, "job_type": jt, "settings": settings, "tasks": tasks}, "", " ")
	if err != nil {
		fail("cannot write the job as JSON: %v", err)
	}
	fmt.Println(string(out))
}
